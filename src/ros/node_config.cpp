#include "toa_imu_localization/ros/node_config.h"

#include <cmath>
#include <set>

namespace til {
namespace ros_layer {

std::string packageSourceDir() { return TIL_SOURCE_DIR; }

void BaseStationSelection::read(ParamReader& r) {
  base_stations_file = packageSourceDir() + "/config/base_stations.yaml";
  r.get("base_stations_file", &base_stations_file);
  r.get("num_bs", &num_bs);
  r.get("bs_ids", &bs_ids);
}

std::vector<radio::RadioBaseStation> BaseStationSelection::load(ParamReader& r) const {
  std::vector<radio::RadioBaseStation> all;
  try {
    all = radio::loadBaseStations(base_stations_file);
  } catch (const std::exception& e) {
    r.problem("base_stations_file: " + std::string(e.what()));
    return {};
  }
  std::vector<radio::RadioBaseStation> out;
  if (bs_ids.empty()) {
    if (num_bs < 1 || num_bs > int(all.size()))
      r.problem("num_bs: " + std::to_string(num_bs) + " is not in 1.." + std::to_string(all.size()));
    for (int i = 0; i < num_bs && i < int(all.size()); ++i) out.push_back(all[i]);
    return out;
  }
  std::set<int> seen;
  for (int id : bs_ids) {
    bool found = false;
    for (const auto& b : all)
      if (b.bs.id == id) out.push_back(b), found = true;
    if (!found) r.problem("bs_ids: no base station with id " + std::to_string(id) + " in " + base_stations_file);
    if (!seen.insert(id).second) r.problem("bs_ids: id " + std::to_string(id) + " appears twice");
  }
  return out;
}

std::vector<std::string> ToaGeneratorNodeConfig::read(ParamReader& r) {
  scenario_dir = packageSourceDir() + "/config/scenarios";
  r.get("scenario_dir", &scenario_dir);
  r.get("scenario", &scenario);
  r.get("mode", &mode);
  r.get("seed", &seed);
  r.get("rate_hz", &generator.epoch_rate_hz);
  std::vector<double> ant{0, 0, 0};
  r.getFixed("antenna_in_body_m", &ant, 3);
  generator.antenna_in_body = Vec3(ant[0], ant[1], ant[2]);
  bss.read(r);
  gt.read(r);
  r.get("frame_id", &frame_id);
  r.get("toa_topic", &toa_topic);
  r.get("truth_topic", &truth_topic);
  r.get("max_gt_gap_s", &max_gt_gap_s);
  r.get("reset_on_time_jump_s", &reset_on_time_jump_s);
  r.get("missing_topic_warn_s", &missing_topic_warn_s);
  r.checkUnknown();
  if (seed < 0) r.problem("seed: must be >= 0");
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

namespace {
void getVec3(ParamReader& r, const std::string& key, Vec3* v) {
  std::vector<double> x{v->x(), v->y(), v->z()};
  r.getFixed(key, &x, 3);
  *v = Vec3(x[0], x[1], x[2]);
}
void getGravity(ParamReader& r, backend::ImuNoiseParams* imu) {
  double g = -imu->gravity_world.z();
  r.get("gravity_mps2", &g);
  imu->gravity_world = Vec3(0, 0, -g);
}
}  // namespace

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
  if (name == "graph") readGraph(r);
  else readFilter(r);
  bss.read(r);
  gt.read(r);
  r.get("use_ground_truth", &use_ground_truth);
  r.get("imu_topic", &imu_topic);
  r.get("toa_topic", &toa_topic);
  r.get("map_frame", &map_frame);
  r.get("base_frame", &base_frame);
  r.get("odometry_topic", &odometry_topic);
  r.get("status_topic", &status_topic);
  r.get("publish_tf", &publish_tf);
  auto& in = seq.init;
  r.get("init_mode", &in.mode);
  getVec3(r, "initial_position_m", &in.position_m);
  getVec3(r, "initial_rpy_rad", &in.rpy_rad);
  getVec3(r, "initial_velocity_mps", &in.velocity_mps);
  getVec3(r, "initial_gyro_bias_radps", &in.gyro_bias_radps);
  getVec3(r, "initial_acc_bias_mps2", &in.acc_bias_mps2);
  r.get("static_window_s", &in.static_window_s);
  r.get("toa_rate_hz", &seq.toa_rate_hz);
  r.get("toa_wait_s", &seq.toa_wait_s);
  r.get("reset_on_time_jump_s", &seq.reset_on_time_jump_s);
  r.get("max_recoveries", &seq.max_recoveries);
  int fail_at = -1;
  r.get("test_fail_at_epoch", &fail_at);
  seq.fail_at_epoch = fail_at;
  r.get("imu_queue_size", &imu_queue_size);
  r.get("toa_queue_size", &toa_queue_size);
  r.get("missing_topic_warn_s", &missing_topic_warn_s);
  r.get("exit_when_idle_s", &exit_when_idle_s);
  r.get("output_dir", &output_dir);
  r.checkUnknown();
  for (const auto& p : seq.validate(use_ground_truth)) r.problem(p);
  if (imu_queue_size < 1) r.problem("imu_queue_size: must be >= 1");
  if (toa_queue_size < 1) r.problem("toa_queue_size: must be >= 1");
  if (!(missing_topic_warn_s > 0)) r.problem("missing_topic_warn_s: must be > 0");
  if (!(exit_when_idle_s >= 0)) r.problem("exit_when_idle_s: must be >= 0");
  if (map_frame.empty() || base_frame.empty()) r.problem("map_frame / base_frame: must not be empty");
  std::vector<BaseStation> stations;
  for (const auto& b : bss.load(r)) stations.push_back(b.bs);
  if (name == "graph") {
    if (!(path_rate_hz > 0)) r.problem("path_rate_hz: must be > 0");
    if (final_refine_iterations < 0) r.problem("final_refine_iterations: must be >= 0");
    if (!(covariance_sigma_scale > 0)) r.problem("covariance_sigma_scale: must be > 0");
    graph.base_stations = stations;
    for (const auto& p : graph.validate()) r.problem(p);
  } else {
    input.base_stations = stations;
    pf.input = input;
    eskf.input = input;
    for (const auto& p : name == "pf" ? pf.validate() : input.validate()) r.problem(p);
  }
  return r.problems();
}

void EstimatorNodeConfig::readGraph(ParamReader& r) {
  auto& e = graph;
  r.get("node_rate_hz", &e.node_rate_hz);
  r.get("prior_rot_sigma_rad", &e.prior_rot_sigma_rad);
  r.get("prior_pos_sigma_m", &e.prior_pos_sigma_m);
  r.get("prior_vel_sigma_mps", &e.prior_vel_sigma_mps);
  r.get("prior_bias_gyro_sigma", &e.prior_bias_gyro_sigma);
  r.get("prior_bias_acc_sigma", &e.prior_bias_acc_sigma);
  r.get("bs_prior_sigma_m", &e.bs_prior_sigma_m);
  r.get("range_time_tolerance_s", &e.range_time_tolerance_s);
  r.get("range_sigma_floor_m", &e.range_sigma_floor_m);
  r.get("max_range_m", &e.max_range_m);
  r.get("max_imu_gap_s", &e.max_imu_gap_s);
  r.get("range_robust_kernel", &e.range_robust_kernel);
  r.get("range_robust_threshold", &e.range_robust_threshold);
  getVec3(r, "lever_arm_body_m", &e.lever_arm_body_m);
  r.get("gyro_noise_density", &e.imu.gyro_noise_density);
  r.get("acc_noise_density", &e.imu.acc_noise_density);
  r.get("gyro_random_walk", &e.imu.gyro_random_walk);
  r.get("acc_random_walk", &e.imu.acc_random_walk);
  r.get("integration_sigma", &e.imu.integration_sigma);
  getGravity(r, &e.imu);
  r.get("relinearize_threshold", &e.smoother.relinearize_threshold);
  r.get("relinearize_skip", &e.smoother.relinearize_skip);
  r.get("wildfire_threshold", &e.smoother.wildfire_threshold);
  r.get("path_topic", &path_topic);
  r.get("ground_truth_path_topic", &gt_path_topic);
  r.get("markers_topic", &markers_topic);
  r.get("path_rate_hz", &path_rate_hz);
  r.get("final_refine_iterations", &final_refine_iterations);
  r.get("write_problem", &write_problem);
  r.get("covariance_sigma_scale", &covariance_sigma_scale);
}

void EstimatorNodeConfig::readFilter(ParamReader& r) {
  // Epoch grid, input checks and IMU noise (the same keys and defaults as the estimator's).
  r.get("epoch_rate_hz", &input.epoch_rate_hz);
  r.get("range_time_tolerance_s", &input.range_time_tolerance_s);
  r.get("range_sigma_floor_m", &input.range_sigma_floor_m);
  r.get("max_range_m", &input.max_range_m);
  r.get("max_imu_gap_s", &input.max_imu_gap_s);
  r.get("gyro_noise_density", &input.imu.gyro_noise_density);
  r.get("acc_noise_density", &input.imu.acc_noise_density);
  r.get("gyro_random_walk", &input.imu.gyro_random_walk);
  r.get("acc_random_walk", &input.imu.acc_random_walk);
  getGravity(r, &input.imu);
  if (estimator == "pf") {
    auto& p = pf;
    r.get("particles", &p.particles);
    r.get("resampling", &p.resampling);
    r.get("model", &p.model);
    r.get("beta", &p.beta);
    r.get("pow_factor", &p.pow_factor);
    r.get("adaptive", &p.adaptive);
    r.get("kld_bin_m", &p.kld_bin_m);
    r.get("kld_epsilon", &p.kld_epsilon);
    r.get("kld_z", &p.kld_z);
    r.get("kld_min_particles", &p.kld_min_particles);
    r.get("kld_max_particles", &p.kld_max_particles);
    r.get("acc_noise", &p.acc_noise);
    r.get("acc_noise_z", &p.acc_noise_z);
    r.get("gyro_noise", &p.gyro_noise);
    r.get("yaw_noise", &p.yaw_noise);
    r.get("acc_bias_rw", &p.acc_bias_rw);
    r.get("gyro_bias_rw", &p.gyro_bias_rw);
    r.get("pos_jitter", &p.pos_jitter);
    r.get("range_sigma_scale", &p.range_sigma_scale);
    r.get("likelihood_floor_sigmas", &p.likelihood_floor_sigmas);
    r.get("init_pos_sigma_m", &p.init_pos_sigma_m);
    r.get("init_vel_sigma_mps", &p.init_vel_sigma_mps);
    r.get("init_rot_sigma_rad", &p.init_rot_sigma_rad);
    r.get("init_bias_gyro_sigma", &p.init_bias_gyro_sigma);
    r.get("init_bias_acc_sigma", &p.init_bias_acc_sigma);
    r.get("reinit_pos_sigma_m", &p.reinit_pos_sigma_m);
    r.get("reinit_vel_sigma_mps", &p.reinit_vel_sigma_mps);
    r.get("reinit_after_collapses", &p.reinit_after_collapses);
    int seed = int(p.seed);
    r.get("seed", &seed);
    if (seed < 0) r.problem("seed: must be >= 0");
    p.seed = std::uint64_t(seed < 0 ? 0 : seed);
    r.get("particles_topic", &particles_topic);
    r.get("particles_published", &particles_published);
    if (particles_published < 1) r.problem("particles_published: must be >= 1");
  } else {
    auto& p = eskf;
    r.get("acc_noise_scale", &p.acc_noise_scale);
    r.get("gyro_noise_scale", &p.gyro_noise_scale);
    r.get("acc_rw_scale", &p.acc_rw_scale);
    r.get("gyro_rw_scale", &p.gyro_rw_scale);
    r.get("range_sigma_scale", &p.range_sigma_scale);
    r.get("gate_chi2", &p.gate_chi2);
    r.get("init_pos_sigma_m", &p.init_pos_sigma_m);
    r.get("init_vel_sigma_mps", &p.init_vel_sigma_mps);
    r.get("init_rot_sigma_rad", &p.init_rot_sigma_rad);
    r.get("init_bias_gyro_sigma", &p.init_bias_gyro_sigma);
    r.get("init_bias_acc_sigma", &p.init_bias_acc_sigma);
    getVec3(r, "lever_arm_body_m", &p.lever_arm_body_m);
    for (double v : {p.acc_noise_scale, p.gyro_noise_scale, p.acc_rw_scale, p.gyro_rw_scale, p.range_sigma_scale,
                     p.init_pos_sigma_m, p.init_vel_sigma_mps, p.init_rot_sigma_rad, p.init_bias_gyro_sigma,
                     p.init_bias_acc_sigma})
      if (!(v > 0) || !std::isfinite(v)) {
        r.problem("eskf noise scales and initial sigmas must be positive and finite");
        break;
      }
    if (!(p.gate_chi2 >= 0)) r.problem("gate_chi2: must be >= 0");
  }
}

}  // namespace ros_layer
}  // namespace til
