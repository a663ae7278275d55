// calibrate_uwb: per-anchor range bias and IMU white-noise densities from a UTIL UWB recording at rest. See --help.
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <numeric>
#include <sstream>

#include "toa_imu_localization/io/dataset_io.h"
#include "toa_imu_localization/io/json_io.h"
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

Json v3(const Vec3& v) { return Json::array({jsonNumber(v.x()), jsonNumber(v.y()), jsonNumber(v.z())}); }

}  // namespace

int main(int argc, char** argv) {
  std::string data, out, report, missing = "mean", config = std::string(TIL_SOURCE_DIR) + "/config/util_uwb.yaml";
  std::optional<Vec3> lever;
  for (int i = 1; i < argc; ++i) {
    const std::string f = argv[i];
    auto val = [&]() -> std::string {
      if (i + 1 >= argc) usageError(f + " needs a value");
      return argv[++i];
    };
    if (f == "-h" || f == "--help") return std::cout << kUsage, 0;
    else if (f == "--data") data = val();
    else if (f == "--out") out = val();
    else if (f == "--config") config = val();
    else if (f == "--lever-arm") lever = parseVec3(f, val());
    else if (f == "--missing") {
      missing = val();
      if (missing != "mean" && missing != "none") usageError("--missing must be mean or none");
    } else if (f == "--report") report = val();
    else usageError("unknown option '" + f + "'");
  }
  if (data.empty() || out.empty()) usageError("--data DIR and --out FILE.yaml are required");
  try {
    UtilUwbOptions uo;
    {
      YAML::Node root;
      try {
        root = YAML::LoadFile(config);
      } catch (const std::exception& e) {
        throw std::runtime_error("--config " + config + ": " + e.what());
      }
      if (!lever) {
        if (!root["lever_arm_body_m"]) throw std::runtime_error(config + ": no lever_arm_body_m (or give --lever-arm)");
        const auto v = root["lever_arm_body_m"].as<std::vector<double>>();
        if (v.size() != 3) throw std::runtime_error(config + ": lever_arm_body_m needs 3 numbers");
        lever = Vec3(v[0], v[1], v[2]);
      }
      if (root["offline_run"] && root["offline_run"]["groundtruth_latency_s"])
        uo.groundtruth_latency_s = root["offline_run"]["groundtruth_latency_s"].as<double>();
    }
    const UtilUwbDataset u = loadUtilUwb(data, uo);
    for (const auto& w : u.warnings) std::cerr << "calibrate_uwb: warning: " << w << "\n";
    if (u.twr.empty()) throw std::runtime_error(data + ": no two-way ranges (twr.csv) to calibrate the bias from");
    const auto stats = pipeline::rangeBiasStats(u.twr, u.data.groundtruth, u.anchors, *lever);
    if (stats.empty()) throw std::runtime_error(data + ": no range has ground truth within 50 ms");
    std::optional<double> fill;
    if (missing == "mean") {
      double s = 0;
      for (const auto& kv : stats) s += kv.second.median_m;
      fill = s / double(stats.size());
    }
    const auto stations = pipeline::withRangeBiases(u.anchors, stats, fill);
    std::vector<std::string> comment = {
        "UTIL UWB anchors of " + u.anchors_path + " (station id = anchor id + 1) with the two-way-ranging bias",
        "range_bias_m = median(measured - true range) from " + data + " (scripts/calibrate_uwb; docs/util_uwb.md),",
        "lever arm [" + std::to_string(lever->x()) + ", " + std::to_string(lever->y()) + ", " +
            std::to_string(lever->z()) + "] m."};
    for (const auto& s : stations)
      if (!stats.count(s.bs.id))
        comment.push_back("station " + std::to_string(s.bs.id) + " (anchor " + std::to_string(utilAnchorId(s.bs.id)) +
                          ") has no range in that log: " +
                          (fill ? "given the mean bias of the others" : "left without a bias"));
    writeDeployment(out, stations, comment);

    std::printf("anchor  station  ranges  bias(median) [m]  mean [m]  robust std [m]  outliers>1m\n");
    Json js;
    js["data"] = data;
    js["lever_arm_body_m"] = v3(*lever);
    js["range_bias"] = Json::array();
    for (const auto& s : stations) {
      const auto it = stats.find(s.bs.id);
      if (it == stats.end()) {
        std::printf("%6d  %7d  %6d  %s\n", utilAnchorId(s.bs.id), s.bs.id, 0,
                    fill ? ("(mean of the others: " + std::to_string(*fill) + ")").c_str() : "(no ranges)");
        continue;
      }
      const auto& b = it->second;
      std::printf("%6d  %7d  %6zu  %16.4f  %8.4f  %14.4f  %11zu\n", utilAnchorId(s.bs.id), s.bs.id, b.count, b.median_m,
                  b.mean_m, b.robust_std_m, b.outliers);
      js["range_bias"].push_back({{"anchor_id", utilAnchorId(s.bs.id)},
                                  {"bs_id", s.bs.id},
                                  {"count", b.count},
                                  {"median_m", jsonNumber(b.median_m)},
                                  {"mean_m", jsonNumber(b.mean_m)},
                                  {"robust_std_m", jsonNumber(b.robust_std_m)},
                                  {"outliers", b.outliers}});
    }
    const auto w = pipeline::imuWhiteNoise(u.data.imu);
    std::printf("IMU at %.1f Hz (%zu samples)\n", w.rate_hz, u.data.imu.size());
    std::printf("  gyro density x/y/z  %.3e %.3e %.3e rad/s/sqrt(Hz)  (Allan 1 s: %.3e %.3e %.3e rad/s)\n",
                w.gyro_density.x(), w.gyro_density.y(), w.gyro_density.z(), w.gyro_allan_1s.x(), w.gyro_allan_1s.y(),
                w.gyro_allan_1s.z());
    std::printf("  acc density x/y/z   %.3e %.3e %.3e m/s^2/sqrt(Hz)  (Allan 1 s: %.3e %.3e %.3e m/s^2)\n",
                w.acc_density.x(), w.acc_density.y(), w.acc_density.z(), w.acc_allan_1s.x(), w.acc_allan_1s.y(),
                w.acc_allan_1s.z());
    std::printf("  random walk bounds (tau %.1f s): gyro %.3e  acc %.3e\n", w.tau_max_s, w.gyro_random_walk_bound.maxCoeff(),
                w.acc_random_walk_bound.maxCoeff());
    std::printf("  settings: gyro_noise_density: %.3e  acc_noise_density: %.3e (largest axis)\n",
                w.gyro_density.maxCoeff(), w.acc_density.maxCoeff());
    std::printf("wrote %s\n", out.c_str());
    js["imu"] = {{"rate_hz", jsonNumber(w.rate_hz)},
                 {"gyro_noise_density", v3(w.gyro_density)},
                 {"acc_noise_density", v3(w.acc_density)},
                 {"gyro_allan_1s", v3(w.gyro_allan_1s)},
                 {"acc_allan_1s", v3(w.acc_allan_1s)},
                 {"gyro_random_walk_bound", v3(w.gyro_random_walk_bound)},
                 {"acc_random_walk_bound", v3(w.acc_random_walk_bound)},
                 {"tau_max_s", jsonNumber(w.tau_max_s)}};
    if (!report.empty()) writeJsonFile(report, js);
  } catch (const std::exception& e) {
    std::cerr << "calibrate_uwb: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
