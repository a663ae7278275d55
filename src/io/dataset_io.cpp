/// @file dataset_io.cpp
/// @brief EuRoC ASL and TUM readers/writers. Stamps in ASL files are parsed as int64 nanoseconds first (a double
/// cannot hold 1.4e18 ns exactly) and only then turned into seconds, split into whole and fractional seconds so that
/// the conversion rounds once.
#include "toa_imu_localization/io/dataset_io.h"

#include "text_fields.h"
#include "toa_imu_localization/io/number_text.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

namespace til {

namespace fs = std::filesystem;
using namespace io_detail;

namespace {

std::ofstream openForWrite(const std::string& path) {
  std::ofstream out(path, std::ios::trunc);
  if (!out) throw DatasetError(path + ": cannot open for writing");
  return out;
}

void ensureParent(const std::string& path) {
  const fs::path p = fs::path(path).parent_path();
  if (!p.empty()) {
    std::error_code ec;
    fs::create_directories(p, ec);
    if (ec) throw DatasetError(p.string() + ": cannot create directory: " + ec.message());
  }
}

void finish(std::ofstream& out, const std::string& path) {
  out.flush();
  if (!out) throw DatasetError(path + ": write failed");
}

void checkStamps(const std::string& path, const std::vector<int64_t>& stamps_ns, size_t rows) {
  if (!stamps_ns.empty() && stamps_ns.size() != rows)
    throw DatasetError(path + ": " + std::to_string(stamps_ns.size()) + " ns stamps for " + std::to_string(rows) +
                       " rows");
}

void writeGroundTruth(const std::string& path, const Trajectory& traj, const std::vector<int64_t>& stamps_ns,
                      const std::vector<Vec3>& v_world, const std::vector<ImuBiasSample>& biases);


}  // namespace

double nsToSeconds(int64_t ns) {
  // Whole seconds are exact in a double; the fraction then rounds once.
  int64_t s = ns / kNsPerS, r = ns % kNsPerS;
  if (r < 0) {
    r += kNsPerS;
    s -= 1;
  }
  return static_cast<double>(s) + static_cast<double>(r) * 1e-9;
}

int64_t secondsToNs(double t_s) {
  const double whole = std::floor(t_s);
  const double frac = t_s - whole;  // exact (Sterbenz)
  return static_cast<int64_t>(whole) * kNsPerS + static_cast<int64_t>(std::llround(frac * 1e9));
}

std::vector<ImuSample> readEurocImuCsv(const std::string& path) { return readEurocImuCsv(path, nullptr); }

std::vector<ImuSample> readEurocImuCsv(const std::string& path, std::vector<int64_t>* stamps_ns) {
  return withFile(path, [&](TextInput in) { return readEurocImuCsv(in, stamps_ns); });
}

std::vector<ImuSample> readEurocImuCsv(TextInput src, std::vector<int64_t>* stamps_ns) {
  const std::string path = src.name;
  std::vector<ImuSample> out;
  if (stamps_ns) stamps_ns->clear();
  forEachDataLine(src, true, [&](const std::vector<std::string_view>& f, size_t line) {
    requireFields(f, 7, 7, path, line);
    ImuSample s;
    const int64_t ns = parseNs(f[0], path, line);
    if (stamps_ns) stamps_ns->push_back(ns);
    s.t_s = nsToSeconds(ns);
    for (int i = 0; i < 3; ++i) s.gyro_radps[i] = parseDouble(f[1 + i], path, line, "gyro value");
    for (int i = 0; i < 3; ++i) s.acc_mps2[i] = parseDouble(f[4 + i], path, line, "accel value");
    out.push_back(s);
  });
  return out;
}

Trajectory readEurocGroundTruthCsv(const std::string& path) { return readEurocGroundTruthCsv(path, nullptr); }

Trajectory readEurocGroundTruthCsv(const std::string& path, std::vector<int64_t>* stamps_ns) {
  return withFile(path, [&](TextInput in) { return readEurocGroundTruthCsv(in, stamps_ns); });
}

Trajectory readEurocGroundTruthCsv(TextInput src, std::vector<int64_t>* stamps_ns) {
  const std::string path = src.name;
  Trajectory out;
  if (stamps_ns) stamps_ns->clear();
  forEachDataLine(src, true, [&](const std::vector<std::string_view>& f, size_t line) {
    requireFields(f, 8, 1000, path, line);
    StampedPose p;
    const int64_t ns = parseNs(f[0], path, line);
    if (stamps_ns) stamps_ns->push_back(ns);
    p.t_s = nsToSeconds(ns);
    for (int i = 0; i < 3; ++i) p.p_body_in_world[i] = parseDouble(f[1 + i], path, line, "position");
    double q[4];
    for (int i = 0; i < 4; ++i) q[i] = parseDouble(f[4 + i], path, line, "quaternion");
    for (size_t i = 8; i < f.size(); ++i) parseDouble(f[i], path, line, "value");  // extra columns must be numbers
    p.q_world_body = makeUnitQuat(q[0], q[1], q[2], q[3], path, line);
    out.push_back(p);
  });
  return out;
}

Trajectory readTum(const std::string& path) {
  return withFile(path, [](TextInput in) { return readTum(in); });
}

Trajectory readTum(TextInput src) {
  const std::string path = src.name;
  Trajectory out;
  forEachDataLine(src, false, [&](const std::vector<std::string_view>& f, size_t line) {
    requireFields(f, 8, 8, path, line);
    StampedPose p;
    p.t_s = parseDouble(f[0], path, line, "timestamp");
    for (int i = 0; i < 3; ++i) p.p_body_in_world[i] = parseDouble(f[1 + i], path, line, "position");
    double q[4];  // x y z w
    for (int i = 0; i < 4; ++i) q[i] = parseDouble(f[4 + i], path, line, "quaternion");
    p.q_world_body = makeUnitQuat(q[3], q[0], q[1], q[2], path, line);
    out.push_back(p);
  });
  return out;
}

TrajectoryFormat detectTrajectoryFormat(const std::string& path) {
  return withFile(path, [](TextInput in) { return detectTrajectoryFormat(in); });
}

TrajectoryFormat detectTrajectoryFormat(TextInput src) {
  const std::string& path = src.name;
  std::string line;
  while (std::getline(src.in, line)) {
    const std::string_view t = trim(line);
    if (t.empty() || t.front() == '#' || std::isalpha(static_cast<unsigned char>(t.front()))) continue;
    if (t.find(',') != std::string_view::npos) return TrajectoryFormat::kEurocAsl;
    return TrajectoryFormat::kTum;
  }
  throw DatasetError(path + ": no data lines, cannot tell TUM from EuRoC ASL");
}

Trajectory readTrajectory(const std::string& path) {
  return detectTrajectoryFormat(path) == TrajectoryFormat::kEurocAsl ? readEurocGroundTruthCsv(path) : readTum(path);
}

Trajectory readTrajectory(TextInput src) {
  // Two passes (the format, then the rows) over one copy of the text.
  const std::string text(std::istreambuf_iterator<char>(src.in), {});
  std::istringstream a(text), b(text);
  return detectTrajectoryFormat(TextInput{a, src.name}) == TrajectoryFormat::kEurocAsl
             ? readEurocGroundTruthCsv(TextInput{b, src.name})
             : readTum(TextInput{b, src.name});
}

DatasetPaths findDataset(const std::string& dir) {
  if (!fs::is_directory(dir)) throw DatasetError(dir + ": not a directory");
  const fs::path d(dir);
  DatasetPaths p;
  if (isUtilUwbFolder(dir)) {
    p.imu_path = (d / "imu.csv").string();
    p.groundtruth_path = (d / "gt_pose.csv").string();
    p.layout = DatasetLayout::kUtilUwb;
    return p;
  }
  for (const fs::path& mav0 : {d / "mav0", d}) {
    const fs::path imu = mav0 / "imu0" / "data.csv";
    const fs::path gt = mav0 / "state_groundtruth_estimate0" / "data.csv";
    if (fs::is_regular_file(imu) && fs::is_regular_file(gt)) {
      p.imu_path = imu.string();
      p.groundtruth_path = gt.string();
      p.groundtruth_format = TrajectoryFormat::kEurocAsl;
      return p;
    }
  }
  if (fs::is_regular_file(d / "imu0.csv")) {
    p.imu_path = (d / "imu0.csv").string();
    if (fs::is_regular_file(d / "groundtruth_ns.csv")) {
      p.groundtruth_path = (d / "groundtruth_ns.csv").string();
      p.groundtruth_format = TrajectoryFormat::kEurocAsl;
      return p;
    }
    if (fs::is_regular_file(d / "groundtruth.csv")) {
      p.groundtruth_path = (d / "groundtruth.csv").string();
      p.groundtruth_format = TrajectoryFormat::kTum;
      return p;
    }
  }
  throw DatasetError(dir +
                     ": no dataset found (expected mav0/imu0/data.csv + mav0/state_groundtruth_estimate0/data.csv, "
                     "or imu0.csv + groundtruth_ns.csv / groundtruth.csv, or the UTIL UWB imu.csv + anchors.csv + "
                     "twr.csv / tdoa.csv)");
}

Trajectory loadGroundTruth(const std::string& dir_or_file, std::string* used_path) {
  std::string path = dir_or_file;
  if (fs::is_directory(dir_or_file)) {
    // The same places loadDataset looks, without requiring an IMU file beside the ground truth.
    const fs::path d(dir_or_file);
    path.clear();
    if (isUtilUwbFolder(dir_or_file)) {
      if (used_path) *used_path = (d / "gt_pose.csv").string();
      return withFile((d / "gt_pose.csv").string(), [](TextInput in) { return readUtilGroundTruthCsv(in, UtilUwbOptions{}.groundtruth_latency_s); });
    }
    for (const fs::path& c : {d / "mav0/state_groundtruth_estimate0/data.csv", d / "state_groundtruth_estimate0/data.csv",
                              d / "groundtruth_ns.csv", d / "groundtruth.csv"})
      if (fs::is_regular_file(c)) {
        path = c.string();
        break;
      }
    if (path.empty()) throw DatasetError(dir_or_file + ": no ground-truth file found (mav0/state_groundtruth_estimate0/data.csv, groundtruth_ns.csv or groundtruth.csv)");
  }
  if (used_path) *used_path = path;
  return readTrajectory(path);
}

Dataset loadDataset(const std::string& dir) {
  const DatasetPaths p = findDataset(dir);
  Dataset ds;
  ds.imu_path = p.imu_path;
  ds.groundtruth_path = p.groundtruth_path;
  if (p.layout == DatasetLayout::kUtilUwb) {
    ds.imu = withFile(p.imu_path, [](TextInput in) { return readUtilImuCsv(in); });
    if (fs::is_regular_file(p.groundtruth_path))  // optional in this layout
      ds.groundtruth = withFile(p.groundtruth_path, [](TextInput in) {
        return readUtilGroundTruthCsv(in, UtilUwbOptions{}.groundtruth_latency_s);
      });
    return ds;
  }
  ds.imu = readEurocImuCsv(p.imu_path, &ds.imu_stamps_ns);
  if (p.groundtruth_format == TrajectoryFormat::kEurocAsl) {
    ds.groundtruth = readEurocGroundTruthCsv(p.groundtruth_path, &ds.groundtruth_stamps_ns);
  } else {
    ds.groundtruth = readTum(p.groundtruth_path);
    for (const StampedPose& q : ds.groundtruth) ds.groundtruth_stamps_ns.push_back(secondsToNs(q.t_s));
  }
  return ds;
}

void writeEurocImuCsv(const std::string& path, const std::vector<ImuSample>& imu) { writeEurocImuCsv(path, imu, {}); }

void writeEurocImuCsv(const std::string& path, const std::vector<ImuSample>& imu,
                      const std::vector<int64_t>& stamps_ns) {
  checkStamps(path, stamps_ns, imu.size());
  ensureParent(path);
  std::ofstream out = openForWrite(path);
  out << "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
         "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n";
  for (size_t k = 0; k < imu.size(); ++k) {
    const ImuSample& s = imu[k];
    out << (stamps_ns.empty() ? secondsToNs(s.t_s) : stamps_ns[k]);
    for (int i = 0; i < 3; ++i) out << ',' << fmtExact(s.gyro_radps[i]);
    for (int i = 0; i < 3; ++i) out << ',' << fmtExact(s.acc_mps2[i]);
    out << '\n';
  }
  finish(out, path);
}

void writeEurocGroundTruthCsv(const std::string& path, const Trajectory& traj) {
  writeGroundTruth(path, traj, {}, {}, {});
}

void writeEurocGroundTruthCsv(const std::string& path, const Trajectory& traj, const std::vector<int64_t>& stamps_ns) {
  writeGroundTruth(path, traj, stamps_ns, {}, {});
}

void writeEurocGroundTruthCsv(const std::string& path, const Trajectory& traj, const std::vector<Vec3>& v_world,
                              const std::vector<ImuBiasSample>& biases, const std::vector<int64_t>& stamps_ns) {
  writeGroundTruth(path, traj, stamps_ns, v_world, biases);
}

namespace {
void writeGroundTruth(const std::string& path, const Trajectory& traj, const std::vector<int64_t>& stamps_ns,
                      const std::vector<Vec3>& v_world, const std::vector<ImuBiasSample>& biases) {
  checkStamps(path, stamps_ns, traj.size());
  const bool full = !v_world.empty() || !biases.empty();
  if (full && (v_world.size() != traj.size() || biases.size() != traj.size()))
    throw DatasetError(path + ": velocity/bias columns must have one row per pose (" + std::to_string(traj.size()) +
                       "), got " + std::to_string(v_world.size()) + " and " + std::to_string(biases.size()));
  ensureParent(path);
  std::ofstream out = openForWrite(path);
  out << "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z []";
  if (full)
    out << ",v_RS_R_x [m s^-1],v_RS_R_y [m s^-1],v_RS_R_z [m s^-1],b_w_RS_S_x [rad s^-1],b_w_RS_S_y [rad s^-1],"
           "b_w_RS_S_z [rad s^-1],b_a_RS_S_x [m s^-2],b_a_RS_S_y [m s^-2],b_a_RS_S_z [m s^-2]";
  out << '\n';
  for (size_t k = 0; k < traj.size(); ++k) {
    const StampedPose& p = traj[k];
    out << (stamps_ns.empty() ? secondsToNs(p.t_s) : stamps_ns[k]);
    for (int i = 0; i < 3; ++i) out << ',' << fmtExact(p.p_body_in_world[i]);
    const Quat& q = p.q_world_body;
    out << ',' << fmtExact(q.w()) << ',' << fmtExact(q.x()) << ',' << fmtExact(q.y()) << ',' << fmtExact(q.z());
    if (full) {
      for (int i = 0; i < 3; ++i) out << ',' << fmtExact(v_world[k][i]);
      for (int i = 0; i < 3; ++i) out << ',' << fmtExact(biases[k].gyro_radps[i]);
      for (int i = 0; i < 3; ++i) out << ',' << fmtExact(biases[k].acc_mps2[i]);
    }
    out << '\n';
  }
  finish(out, path);
}
}  // namespace

void writeTum(const std::string& path, const Trajectory& traj) {
  ensureParent(path);
  std::ofstream out = openForWrite(path);
  out << "# timestamp(s) tx ty tz qx qy qz qw\n";
  std::string line;
  for (const StampedPose& p : traj) {
    const Quat& q = p.q_world_body;
    line.clear();
    for (const double v : {p.t_s, p.p_body_in_world.x(), p.p_body_in_world.y(), p.p_body_in_world.z(), q.x(), q.y(),
                           q.z(), q.w()}) {
      if (!line.empty()) line += ' ';
      io::appendFixed(line, v, 9);
    }
    line += '\n';
    out.write(line.data(), std::streamsize(line.size()));
  }
  finish(out, path);
}

void writeImuBiasCsv(const std::string& path, const std::vector<ImuBiasSample>& biases,
                     const std::vector<int64_t>& stamps_ns) {
  checkStamps(path, stamps_ns, biases.size());
  ensureParent(path);
  std::ofstream out = openForWrite(path);
  out << "#timestamp [ns],b_w_RS_S_x [rad s^-1],b_w_RS_S_y [rad s^-1],b_w_RS_S_z [rad s^-1],"
         "b_a_RS_S_x [m s^-2],b_a_RS_S_y [m s^-2],b_a_RS_S_z [m s^-2]\n";
  for (size_t k = 0; k < biases.size(); ++k) {
    const ImuBiasSample& b = biases[k];
    out << (stamps_ns.empty() ? secondsToNs(b.t_s) : stamps_ns[k]);
    for (int i = 0; i < 3; ++i) out << ',' << fmtExact(b.gyro_radps[i]);
    for (int i = 0; i < 3; ++i) out << ',' << fmtExact(b.acc_mps2[i]);
    out << '\n';
  }
  finish(out, path);
}

std::vector<ImuBiasSample> readImuBiasCsv(const std::string& path) {
  return withFile(path, [](TextInput in) { return readImuBiasCsv(in); });
}

std::vector<ImuBiasSample> readImuBiasCsv(TextInput src) {
  const std::string path = src.name;
  std::vector<ImuBiasSample> out;
  forEachDataLine(src, true, [&](const std::vector<std::string_view>& f, size_t line) {
    requireFields(f, 7, 7, path, line);
    ImuBiasSample b;
    b.t_s = nsToSeconds(parseNs(f[0], path, line));
    for (int i = 0; i < 3; ++i) b.gyro_radps[i] = parseDouble(f[1 + i], path, line, "gyro bias");
    for (int i = 0; i < 3; ++i) b.acc_mps2[i] = parseDouble(f[4 + i], path, line, "accel bias");
    out.push_back(b);
  });
  return out;
}

void writeEurocFolder(const std::string& dir, const Dataset& ds) {
  const fs::path mav0 = fs::path(dir) / "mav0";
  // Exact stamps are used only if they belong to these samples (same count, within 1 us of t_s).
  const auto usable = [](const std::vector<int64_t>& ns, const auto& rows) {
    if (ns.size() != rows.size()) return false;
    for (size_t k = 0; k < ns.size(); ++k)
      if (std::llabs(ns[k] - secondsToNs(rows[k].t_s)) > 1000) return false;
    return true;
  };
  writeEurocImuCsv((mav0 / "imu0" / "data.csv").string(), ds.imu,
                   usable(ds.imu_stamps_ns, ds.imu) ? ds.imu_stamps_ns : std::vector<int64_t>{});
  writeEurocGroundTruthCsv((mav0 / "state_groundtruth_estimate0" / "data.csv").string(), ds.groundtruth,
                           usable(ds.groundtruth_stamps_ns, ds.groundtruth) ? ds.groundtruth_stamps_ns
                                                                            : std::vector<int64_t>{});
}

}  // namespace til
