// calibrate_uwb: per-anchor range bias and IMU white-noise densities from a UTIL UWB recording at rest. See --help.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>

#include "toa_imu_localization/experiment/uwb_calibration.h"

using namespace til;

namespace {

const char* kUsage = R"(Usage: scripts/calibrate_uwb --data DIR --out FILE.yaml [options]

Calibrates from a UTIL UWB folder recorded at rest with ground truth (static_twr_log00; docs/util_uwb.md):
  - the per-anchor two-way-ranging bias: the median of measured - true range, the true range from the ground-truth
    pose (interpolated at the range's stamp) with the tag's lever arm, to the anchor of anchors.csv;
  - the IMU's white-noise densities: std of first differences / sqrt(2) x sqrt(dt) per axis, with the Allan
    deviation at 1 s as a check and upper bounds of the bias random walks.
Writes FILE.yaml, a deployment file of the anchors (station id = anchor id + 1) with range_bias_m, for
scripts/offline_run --bs-file FILE.yaml, and prints the figures.

Options:
  --data DIR          the UTIL folder at rest (imu.csv, gt_pose.csv, anchors.csv, twr.csv)
  --out FILE.yaml     deployment file to write
  --config FILE       read lever_arm_body_m and offline_run: groundtruth_latency_s from this settings file
                      (default: config/util_uwb.yaml)
  --lever-arm X,Y,Z   body-to-antenna offset [m] (overrides --config)
  --missing mean|none an anchor without ranges in DIR: the mean bias of the others (default) or no range_bias_m
  --report FILE.json  also write the figures as JSON
  -h, --help          this text
)";

[[noreturn]] void usageError(const std::string& m) {
  std::cerr << "calibrate_uwb: " << m << "\n(see --help)\n";
  std::exit(2);
}

Vec3 parseVec3(const std::string& what, const std::string& s) {
  std::stringstream ss(s);
  std::string item;
  std::vector<double> v;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double x = std::strtod(item.c_str(), &end);
    if (item.empty() || *end || !std::isfinite(x)) usageError(what + " needs X,Y,Z numbers, got '" + s + "'");
    v.push_back(x);
  }
  if (v.size() != 3) usageError(what + " needs 3 numbers, got '" + s + "'");
  return Vec3(v[0], v[1], v[2]);
}


}  // namespace

int main(int argc, char** argv) {
  pipeline::UwbCalibrationOptions o;
  o.config = std::string(TIL_SOURCE_DIR) + "/config/util_uwb.yaml";
  for (int i = 1; i < argc; ++i) {
    const std::string f = argv[i];
    auto val = [&]() -> std::string {
      if (i + 1 >= argc) usageError(f + " needs a value");
      return argv[++i];
    };
    if (f == "-h" || f == "--help") return std::cout << kUsage, 0;
    else if (f == "--data") o.data = val();
    else if (f == "--out") o.out = val();
    else if (f == "--config") o.config = val();
    else if (f == "--lever-arm") o.lever_arm_body_m = parseVec3(f, val());
    else if (f == "--missing") {
      o.missing = val();
      if (o.missing != "mean" && o.missing != "none") usageError("--missing must be mean or none");
    } else if (f == "--report") o.report = val();
    else usageError("unknown option '" + f + "'");
  }
  if (o.data.empty() || o.out.empty()) usageError("--data DIR and --out FILE.yaml are required");
  try {
    pipeline::calibrateUwb(o, stdout, [](const std::string& w) { std::cerr << "calibrate_uwb: warning: " << w << "\n"; });
  } catch (const std::exception& e) {
    std::cerr << "calibrate_uwb: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
