#include "toa_imu_localization/ros/node_config.h"

#include <ros/package.h>

#include <cmath>
#include <set>

namespace til {
namespace ros_layer {

std::string packageShareDir() {
  // ROS_PACKAGE_PATH decides: the source tree from a devel space, <prefix>/share/toa_imu_localization from an
  // install space. Without a ROS environment (rospack finds nothing), the source tree the package was built from.
  const std::string dir = ros::package::getPath("toa_imu_localization");
  return dir.empty() ? std::string(TIL_SOURCE_DIR) : dir;
}

void BaseStationSelection::read(ParamReader& r) {
  bs_file = packageShareDir() + "/config/base_stations.yaml";
  r.get("bs_file", &bs_file);
  r.get("num_bs", &num_bs);
  r.get("bs_ids", &bs_ids);
}

std::vector<radio::RadioBaseStation> BaseStationSelection::load(ParamReader& r) const {
  std::vector<radio::RadioBaseStation> all;
  try {
    all = loadDeployment(bs_file);
  } catch (const std::exception& e) {
    r.problem("bs_file: " + std::string(e.what()));
    return {};
  }
  if (bs_ids.empty()) {
    try {
      return firstStations(all, num_bs, bs_file);
    } catch (const std::exception& e) {
      r.problem("num_bs: " + std::string(e.what()));
      return {};
    }
  }
  try {
    return stationsWithIds(all, bs_ids, bs_file);
  } catch (const std::exception& e) {
    r.problem("bs_ids: " + std::string(e.what()));
    return {};
  }
}

std::vector<std::string> ToaGeneratorNodeConfig::read(ParamReader& r) {
  scenario_dir = packageShareDir() + "/config/scenarios";
  r.get("scenario_dir", &scenario_dir);
  ParamTable t;
  t.add("scenario", &scenario).add("mode", &mode).add("seed", &seed).add("rate_hz", &generator.epoch_rate_hz);
  t.add("antenna_in_body_m", &generator.antenna_in_body).add("frame_id", &frame_id).add("toa_topic", &toa_topic);
  t.add("truth_topic", &truth_topic).add("max_gt_gap_s", &max_gt_gap_s);
  t.add("reset_on_time_jump_s", &reset_on_time_jump_s).add("missing_topic_warn_s", &missing_topic_warn_s);
  t.add("faults", &faults);
  r.read(t);
  bss.read(r);
  gt.read(r);
  r.checkUnknown();
  if (seed < 0) r.problem("seed: must be >= 0");
  try {
    fault_spec = pipeline::FaultSpec::parse(faults);
  } catch (const std::exception& e) {
    r.problem("faults: " + std::string(e.what()));
  }
  if (!(max_gt_gap_s > 0)) r.problem("max_gt_gap_s: must be > 0");
  if (!(reset_on_time_jump_s > 0)) r.problem("reset_on_time_jump_s: must be > 0");
  if (!(missing_topic_warn_s > 0)) r.problem("missing_topic_warn_s: must be > 0");
  try {
    generator.scenario = radio::loadScenario(scenario_dir, scenario);
  } catch (const std::exception& e) {
    r.problem("scenario: " + std::string(e.what()));
  }
  try {
    generator.mode = radio::parseDetectionMode(mode);
  } catch (const std::exception& e) {
    r.problem("mode: " + std::string(e.what()));
  }
  generator.seed = std::uint64_t(seed < 0 ? 0 : seed);
  generator.base_stations = bss.load(r);
  if (r.problems().empty())
    for (const auto& p : generator.validate()) r.problem(p);
  return r.problems();
}

std::vector<std::string> EstimatorNodeConfig::read(ParamReader& r, const std::string& name) {
  estimator = name;
  if (name != "graph" && name != "pf" && name != "eskf") {
    r.problem("estimator: '" + name + "' is not graph, pf or eskf");
    return r.problems();
  }
  if (name != "graph") {
    base_frame = "base_link_" + name;
    odometry_topic = name + "/odometry";
    status_topic = name + "/status";
    if (name == "pf") particles_topic = "pf/particles";
  }
  // The nodes run the graph in the bounded mode (docs/smoother.md) unless smoother_window_s says otherwise (0: the
  // full smoother of the offline runs).
  est.graph.smoother_window_s = pipeline::kBoundedWindowS;
  // The estimator's own table (the one offline_run --set uses), then the sequencer's, then the node's.
  r.read(est.table(name));
  r.read(seq.table());
  ParamTable t;
  t.add("use_ground_truth", &use_ground_truth).add("imu_topic", &imu_topic).add("toa_topic", &toa_topic);
  t.add("map_frame", &map_frame).add("base_frame", &base_frame).add("odometry_topic", &odometry_topic);
  t.add("status_topic", &status_topic).add("publish_tf", &publish_tf).add("imu_queue_size", &imu_queue_size);
  t.add("toa_queue_size", &toa_queue_size).add("missing_topic_warn_s", &missing_topic_warn_s);
  t.add("worker_wake_after_imu", &worker_wake_after_imu).add("worker_nice", &worker_nice);
  t.add("callback_realtime_priority", &callback_realtime_priority);
  t.add("exit_when_idle_s", &exit_when_idle_s).add("output_dir", &output_dir);
  if (name == "graph") {
    t.add("path_topic", &path_topic).add("ground_truth_path_topic", &gt_path_topic).add("markers_topic", &markers_topic);
    t.add("path_rate_hz", &path_rate_hz).add("final_refine_iterations", &est.refine_iterations);
    t.add("write_problem", &write_problem).add("covariance_sigma_scale", &covariance_sigma_scale);
    t.add("height_topic", &height_topic).add("height_queue_size", &height_queue_size);
  } else if (name == "pf") {
    t.add("particles_topic", &particles_topic).add("particles_published", &particles_published);
  }
  r.read(t);
  // The run's history (every node's estimate, the online record) is kept when the shutdown has a use for it: the
  // ATE against the ground truth, the outputs of output_dir. Otherwise memory stays bounded over any flight length.
  if (!r.has("keep_history")) est.graph.keep_history = use_ground_truth || !output_dir.empty();
  bss.read(r);
  gt.read(r);
  r.checkUnknown();
  for (const auto& p : seq.validate(use_ground_truth)) r.problem(p);
  if (imu_queue_size < 1) r.problem("imu_queue_size: must be >= 1");
  if (toa_queue_size < 1) r.problem("toa_queue_size: must be >= 1");
  if (worker_wake_after_imu < 1) r.problem("worker_wake_after_imu: must be >= 1");
  if (worker_nice < 0 || worker_nice > 19) r.problem("worker_nice: must be in 0..19");
  if (callback_realtime_priority < 0 || callback_realtime_priority > 99)
    r.problem("callback_realtime_priority: must be in 0..99 (0: the normal priority)");
  if (!(missing_topic_warn_s > 0)) r.problem("missing_topic_warn_s: must be > 0");
  if (!(exit_when_idle_s >= 0)) r.problem("exit_when_idle_s: must be >= 0");
  if (map_frame.empty() || base_frame.empty()) r.problem("map_frame / base_frame: must not be empty");
  const auto loaded = bss.load(r);
  est.setStations(loaded);  // positions (and the graph's per-station position priors), as the offline runs
  seq.range_bias_m = rangeBiasesOf(loaded);  // removed from every TOA range by the input sequencer
  if (name == "graph") {
    if (!(path_rate_hz > 0)) r.problem("path_rate_hz: must be > 0");
    if (est.refine_iterations < 0) r.problem("final_refine_iterations: must be >= 0");
    if (!(covariance_sigma_scale > 0)) r.problem("covariance_sigma_scale: must be > 0");
    if (height_queue_size < 1) r.problem("height_queue_size: must be >= 1");
    if (!height_topic.empty() && !(est.graph.max_height_range_m > 0))
      r.problem("height_topic: set, but max_height_range_m is 0 (the height factor is off): set both or neither");
  } else if (name == "pf") {
    if (particles_published < 1) r.problem("particles_published: must be >= 1");
  }
  for (const auto& p : est.validate(name)) r.problem(p);
  return r.problems();
}

}  // namespace ros_layer
}  // namespace til
