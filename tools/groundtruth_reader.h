// Minimal ground-truth reader private to the radio tools (tools/toa_generate, tools/bench_toa).
// TODO(dataset_io): replace with til::loadDataset(dir).groundtruth once src/common/dataset_io.cpp lands; this
// reader exists only so that the radio tools do not depend on that parallel work.
#pragma once

#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

#include "toa_imu_localization/common/types.h"

namespace til::tools {

/// Read ground truth from DIR (flat layout groundtruth_ns.csv / groundtruth.csv, or the official
/// DIR[/mav0]/state_groundtruth_estimate0/data.csv) or from a file (.csv = EuRoC ASL ns, otherwise TUM seconds).
inline Trajectory readGroundTruth(const std::string& dir_or_file, std::string* used_path = nullptr) {
  namespace fs = std::filesystem;
  std::string path = dir_or_file;
  if (fs::is_directory(dir_or_file)) {
    const fs::path d(dir_or_file);
    path.clear();
    for (const fs::path& c : {d / "groundtruth_ns.csv", d / "mav0/state_groundtruth_estimate0/data.csv",
                              d / "state_groundtruth_estimate0/data.csv", d / "groundtruth.csv"})
      if (fs::exists(c)) { path = c.string(); break; }
    if (path.empty()) throw std::runtime_error("--data " + dir_or_file + ": no ground-truth file found");
  }
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read ground truth '" + path + "'");
  const bool asl = fs::path(path).filename() != "groundtruth.csv" && fs::path(path).extension() == ".csv";
  Trajectory out;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.empty() || line[0] == '#') continue;
    for (char& c : line)
      if (c == ',') c = ' ';
    std::istringstream ss(line);
    StampedPose p;
    std::string ts;
    double x, y, z, a, b, c, d;
    if (!(ss >> ts >> x >> y >> z >> a >> b >> c >> d))
      throw std::runtime_error(path + ":" + std::to_string(n) + ": malformed ground-truth line");
    // ASL stamps are integer ns: split into seconds and ns before converting, to keep double precision.
    p.t_s = asl ? static_cast<double>(std::stoll(ts) / 1000000000LL) + static_cast<double>(std::stoll(ts) % 1000000000LL) * 1e-9
                : std::stod(ts);
    p.p_body_in_world = Vec3(x, y, z);
    p.q_world_body = asl ? Quat(a, b, c, d) : Quat(d, a, b, c);  // ASL: w x y z; TUM: x y z w
    p.q_world_body.normalize();
    out.push_back(p);
  }
  if (used_path) *used_path = path;
  return out;
}

}  // namespace til::tools
