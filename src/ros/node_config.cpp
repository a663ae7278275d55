#include "toa_imu_localization/ros/node_config.h"

#include <cmath>
#include <set>

namespace til {
namespace ros_layer {

std::string packageSourceDir() { return TIL_SOURCE_DIR; }

void BaseStationSelection::read(ParamReader& r) {
  bs_file = TIL_DEFAULT_BS_FILE;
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
  std::vector<radio::RadioBaseStation> out;
  if (bs_ids.empty()) {
    try {
      return firstStations(all, num_bs, bs_file);
    } catch (const std::exception& e) {
      r.problem("num_bs: " + std::string(e.what()));
      return {};
    }
  }
  std::set<int> seen;
  for (int id : bs_ids) {
    bool found = false;
    for (const auto& b : all)
      if (b.bs.id == id) out.push_back(b), found = true;
    if (!found) r.problem("bs_ids: no base station with id " + std::to_string(id) + " in " + bs_file);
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

void StreamNodeConfig::readStream(ParamReader& r) {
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
  init.read(r);
  r.get("toa_rate_hz", &toa_rate_hz);
  r.get("toa_wait_s", &toa_wait_s);
  r.get("imu_queue_size", &imu_queue_size);
  r.get("toa_queue_size", &toa_queue_size);
  r.get("reset_on_time_jump_s", &reset_on_time_jump_s);
  r.get("missing_topic_warn_s", &missing_topic_warn_s);
  r.get("exit_when_idle_s", &exit_when_idle_s);
  r.get("output_dir", &output_dir);
}

void StreamNodeConfig::checkStream(ParamReader& r) {
  init.check(r, use_ground_truth);
  if (!(toa_rate_hz > 0)) r.problem("toa_rate_hz: must be > 0");
  if (!(toa_wait_s >= 0)) r.problem("toa_wait_s: must be >= 0");
  if (imu_queue_size < 1) r.problem("imu_queue_size: must be >= 1");
  if (toa_queue_size < 1) r.problem("toa_queue_size: must be >= 1");
  if (!(reset_on_time_jump_s > 0)) r.problem("reset_on_time_jump_s: must be > 0");
  if (!(missing_topic_warn_s > 0)) r.problem("missing_topic_warn_s: must be > 0");
  if (!(exit_when_idle_s >= 0)) r.problem("exit_when_idle_s: must be >= 0");
  if (map_frame.empty() || base_frame.empty()) r.problem("map_frame / base_frame: must not be empty");
}

std::vector<std::string> EstimatorNodeConfig::read(ParamReader& r) {
  auto& e = estimator;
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
  std::vector<double> lever{0, 0, 0};
  r.getFixed("lever_arm_body_m", &lever, 3);
  e.lever_arm_body_m = Vec3(lever[0], lever[1], lever[2]);
  r.get("gyro_noise_density", &e.imu.gyro_noise_density);
  r.get("acc_noise_density", &e.imu.acc_noise_density);
  r.get("gyro_random_walk", &e.imu.gyro_random_walk);
  r.get("acc_random_walk", &e.imu.acc_random_walk);
  r.get("integration_sigma", &e.imu.integration_sigma);
  double g = kGravity;
  r.get("gravity_mps2", &g);
  e.imu.gravity_world = Vec3(0, 0, -g);
  r.get("relinearize_threshold", &e.smoother.relinearize_threshold);
  r.get("relinearize_skip", &e.smoother.relinearize_skip);
  r.get("wildfire_threshold", &e.smoother.wildfire_threshold);
  readStream(r);
  r.get("path_topic", &path_topic);
  r.get("ground_truth_path_topic", &gt_path_topic);
  r.get("markers_topic", &markers_topic);
  r.get("path_rate_hz", &path_rate_hz);
  r.get("final_refine_iterations", &final_refine_iterations);
  r.get("write_problem", &write_problem);
  r.get("covariance_sigma_scale", &covariance_sigma_scale);
  r.checkUnknown();
  checkStream(r);
  if (!(path_rate_hz > 0)) r.problem("path_rate_hz: must be > 0");
  if (final_refine_iterations < 0) r.problem("final_refine_iterations: must be >= 0");
  if (!(covariance_sigma_scale > 0)) r.problem("covariance_sigma_scale: must be > 0");
  e.base_stations.clear();
  for (const auto& b : bss.load(r)) e.base_stations.push_back(b.bs);
  for (const auto& p : e.validate()) r.problem(p);
  return r.problems();
}

namespace {
void getVec3(ParamReader& r, const std::string& key, Vec3* v) {
  std::vector<double> x{v->x(), v->y(), v->z()};
  r.getFixed(key, &x, 3);
  *v = Vec3(x[0], x[1], x[2]);
}
}  // namespace

std::vector<std::string> BaselineNodeConfig::read(ParamReader& r, const std::string& name) {
  estimator = name;
  if (name != "pf" && name != "eskf") {
    r.problem("estimator: '" + name + "' is not pf or eskf");
    return r.problems();
  }
  base_frame = "base_link_" + name;
  odometry_topic = name + "/odometry";
  status_topic = name + "/status";
  if (name == "pf") particles_topic = "pf/particles";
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
  double g = kGravity;
  r.get("gravity_mps2", &g);
  input.imu.gravity_world = Vec3(0, 0, -g);
  if (name == "pf") {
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
  readStream(r);
  r.checkUnknown();
  checkStream(r);
  input.base_stations.clear();
  for (const auto& b : bss.load(r)) input.base_stations.push_back(b.bs);
  pf.input = input;
  eskf.input = input;
  for (const auto& p : name == "pf" ? pf.validate() : input.validate()) r.problem(p);
  return r.problems();
}

}  // namespace ros_layer
}  // namespace til
