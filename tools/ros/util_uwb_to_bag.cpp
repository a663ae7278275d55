// util_uwb_to_bag DIR OUT.bag [--duration S]: a UTIL UWB folder (docs/util_uwb.md) -> rosbag for the estimator node:
// IMU, ground truth (the body pose), the two-way ranges or the TDOA as ToaRangeArray messages, and the downward
// laser ranges as sensor_msgs/Range.
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "toa_imu_localization/io/dataset_io.h"
#include "toa_imu_localization/ros/bag_writer.h"

namespace {
const char* usage =
      "Usage: util_uwb_to_bag DIR OUT.bag [--duration S] [--config FILE] [--no-groundtruth]\n"
      "  DIR: a UTIL UWB folder (imu.csv, anchors.csv, twr.csv or tdoa.csv; gt_pose.csv optional)\n"
      "  --duration S: only up to S seconds after the first ground-truth pose (without one: the first IMU sample)\n"
      "  --no-groundtruth: leave the ground-truth topic out (as a user's flight without Vicon; also without\n"
      "    gt_pose.csv)\n"
      "  --config FILE: offline_run: range_sigma_m (each range's sigma_m) and groundtruth_latency_s of this file\n"
      "    (default: config/util_uwb.yaml of the source tree; config/util_uwb_tdoa.yaml for TDOA)\n"
      "  Writes /imu0 (sensor_msgs/Imu), /vicon/firefly_sbx/firefly_sbx (geometry_msgs/TransformStamped: the body\n"
      "  pose itself, ground-truth stamps minus the 4 ms latency; run the node with ground_truth_is_marker:=false)\n"
      "  and every stamp is the file's t_s + 1 s (a bag cannot hold the log's t = 0)\n"
      "  and /toa (toa_imu_localization/ToaRangeArray: one array per two-way range, station id = anchor id + 1, raw\n"
      "  ranges: the node removes the range_bias_m of its bs_file; or, for a folder with tdoa.csv and no twr.csv, one\n"
      "  per TDOA: type tdoa, bs_id = idB + 1, ref_bs_id = idA + 1), and /tof (sensor_msgs/Range: the downward laser\n"
      "  of tof.csv, when the folder has one; the node's height_topic, set by launch/util_uwb.launch).\n";
}  // namespace

int main(int argc, char** argv) {
  if (argc >= 2 && (std::string(argv[1]) == "-h" || std::string(argv[1]) == "--help")) return std::printf("%s", usage), 0;
  if (argc < 3) return std::fprintf(stderr, "util_uwb_to_bag: expected DIR OUT.bag\n%s", usage), 2;
  til::ros_layer::BagWriteOptions opt;
  opt.T_BS = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};  // the ground truth is the body pose
  // The log's clock starts at 0 (and the latency-corrected ground truth a little before): bag stamps are t_s + 1 s.
  opt.time_offset_s = 1.0;
  std::string config;
  bool no_gt = false;
  std::vector<std::string> args(argv + 3, argv + argc);
  for (auto it = args.begin(); it != args.end();)
    if (*it == "--no-groundtruth") no_gt = true, it = args.erase(it);
    else ++it;
  if (args.size() % 2) return std::fprintf(stderr, "util_uwb_to_bag: an option needs a value\n%s", usage), 2;
  for (size_t i = 0; i + 1 < args.size(); i += 2) {
    const std::string f = args[i];
    const char* v = args[i + 1].c_str();
    if (f == "--config") {
      config = v;
    } else if (f == "--duration") {
      char* end = nullptr;
      opt.duration_s = std::strtod(v, &end);
      if (end == v || *end) return std::fprintf(stderr, "util_uwb_to_bag: --duration needs a number\n"), 2;
    } else {
      return std::fprintf(stderr, "util_uwb_to_bag: unknown option '%s'\n%s", f.c_str(), usage), 2;
    }
  }
  // The shipped settings of the folder's ranging kind, as offline_run picks them.
  if (config.empty()) config = std::string(TIL_SOURCE_DIR) + "/config/" + til::utilUwbSettingsFile(argv[1]);
  try {
    til::UtilUwbOptions uo;
    try {
      const YAML::Node c = YAML::LoadFile(config)["offline_run"];
      if (c["range_sigma_m"]) uo.range_sigma_m = c["range_sigma_m"].as<double>();
      if (c["groundtruth_latency_s"]) uo.groundtruth_latency_s = c["groundtruth_latency_s"].as<double>();
    } catch (const std::exception& e) {
      throw std::runtime_error("--config " + config + ": " + e.what());
    }
    auto u = til::loadUtilUwb(argv[1], uo);
    if (no_gt) u.data.groundtruth.clear(), u.data.groundtruth_stamps_ns.clear();
    opt.ranges_only_ok = true;
    for (const auto& w : u.warnings) std::fprintf(stderr, "util_uwb_to_bag: warning: %s\n", w.c_str());
    opt.ranges = u.twr.empty() ? u.tdoa : u.twr;
    if (opt.ranges.empty()) throw std::runtime_error(std::string(argv[1]) + ": no two-way ranges and no TDOA");
    for (const auto& a : u.anchors) opt.bs_positions[a.bs.id] = a.bs.p_in_world;
    opt.heights = u.data.heights;
    const auto st = til::ros_layer::writeEurocBag(u.data, argv[2], opt);
    std::printf("util_uwb_to_bag: wrote %s: %zu IMU, %zu ground-truth, %zu range, %zu downward-range messages, %.1f s\n",
                argv[2], st.imu, st.groundtruth, st.range_arrays, st.heights, st.t_end - st.t_begin);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "util_uwb_to_bag: %s\n", e.what());
    return 1;
  }
  return 0;
}
