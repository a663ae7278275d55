#include "toa_imu_localization/ros/node_common.h"

#include <Eigen/Geometry>

#include "toa_imu_localization/pipeline/static_alignment.h"

namespace til {
namespace ros_layer {

namespace {
Vec3 v3(const std::vector<double>& v) { return Vec3(v[0], v[1], v[2]); }
}  // namespace

ros::Time stampOf(double t_s) {
  ros::Time r;
  r.fromSec(t_s);
  return r;
}

double msSince(const ros::WallTime& t) { return (ros::WallTime::now() - t).toSec() * 1000.0; }

void InitConfig::read(ParamReader& r) {
  r.get("init_mode", &init_mode);
  r.getFixed("initial_position_m", &initial_position_m, 3);
  r.getFixed("initial_rpy_rad", &initial_rpy_rad, 3);
  r.getFixed("initial_velocity_mps", &initial_velocity_mps, 3);
  r.getFixed("initial_gyro_bias_radps", &initial_gyro_bias_radps, 3);
  r.getFixed("initial_acc_bias_mps2", &initial_acc_bias_mps2, 3);
  r.get("static_window_s", &static_window_s);
}

void InitConfig::check(ParamReader& r, bool use_ground_truth) const {
  if (init_mode != "ground_truth" && init_mode != "config" && init_mode != "static_imu")
    r.problem("init_mode: '" + init_mode + "' is not one of ground_truth, config, static_imu");
  if (init_mode == "ground_truth" && !use_ground_truth)
    r.problem("init_mode: ground_truth needs use_ground_truth: true");
  if (!(static_window_s > 0)) r.problem("static_window_s: must be > 0");
}

InitAttempt initialStateFor(const InitConfig& c, const pipeline::GroundTruthBuffer& gt,
                            std::deque<RangeMeasurement>* toa_before_init, std::vector<ImuSample>* static_window,
                            double* first_toa_t) {
  InitAttempt a;
  if (*first_toa_t < 0) return a;
  pipeline::NavState& x0 = a.x0;
  x0.bias << v3(c.initial_gyro_bias_radps), v3(c.initial_acc_bias_mps2);
  if (c.init_mode == "ground_truth") {
    if (gt.empty()) return a;
    // Start at the first TOA epoch the ground truth covers.
    while (!toa_before_init->empty() && toa_before_init->front().t_s < gt.front().t_s - 1e-9) toa_before_init->pop_front();
    if (toa_before_init->empty()) {
      *first_toa_t = -1.0;
      return a;
    }
    *first_toa_t = toa_before_init->front().t_s;
    const auto x = gt.initialStateAt(*first_toa_t);
    if (!x) return a;
    x0.t_s = x->t_s;
    x0.pose = x->pose;
    x0.v_world = x->v_world;
  } else if (c.init_mode == "config") {
    x0.t_s = *first_toa_t;
    const Vec3 rpy = v3(c.initial_rpy_rad);
    x0.pose.R_world_body = (Eigen::AngleAxisd(rpy.z(), Vec3::UnitZ()) * Eigen::AngleAxisd(rpy.y(), Vec3::UnitY()) *
                            Eigen::AngleAxisd(rpy.x(), Vec3::UnitX())).toRotationMatrix();
    x0.pose.p_body_in_world = v3(c.initial_position_m);
    x0.v_world = v3(c.initial_velocity_mps);
  } else {  // static_imu
    if (static_window->empty() || static_window->back().t_s - static_window->front().t_s < c.static_window_s) return a;
    const auto al = pipeline::alignStatic(*static_window, c.initial_rpy_rad[2]);
    if (!al.ok) {
      a.warn_reason = "static_alignment";
      a.warn = "static alignment failed, retrying with the next window: " + al.problem;
      static_window->clear();
      return a;
    }
    const double t_end = static_window->back().t_s;
    while (!toa_before_init->empty() && toa_before_init->front().t_s < t_end) toa_before_init->pop_front();
    if (toa_before_init->empty()) return a;  // wait for the next TOA epoch
    x0.t_s = toa_before_init->front().t_s;
    x0.pose.R_world_body = al.R_world_body;
    x0.pose.p_body_in_world = v3(c.initial_position_m);
    x0.v_world = v3(c.initial_velocity_mps);
    x0.bias.head<3>() = al.gyro_bias_radps;
  }
  *first_toa_t = x0.t_s;
  a.ready = true;
  return a;
}

}  // namespace ros_layer
}  // namespace til
