#include "toa_imu_localization/ros/baseline_ros.h"

#include <diagnostic_msgs/DiagnosticArray.h>
#include <geometry_msgs/PoseArray.h>
#include <nav_msgs/Odometry.h>

#include <cstdio>
#include <stdexcept>

#include "toa_imu_localization/baseline/eskf.h"
#include "toa_imu_localization/baseline/particle_filter.h"
#include "toa_imu_localization/common/so3.h"
#include "toa_imu_localization/ros/conversions.h"

namespace til {
namespace ros_layer {

namespace {
// Covariances in the estimator's pose tangent [dtheta_body, dp_world] (conversions.h: toRosPoseCovariance) and of
// the world velocity.
struct StateCov {
  MatX pose;  ///< 6x6, empty if unknown
  Mat3 vel = Mat3::Constant(std::numeric_limits<double>::quiet_NaN());
};

// The PF: the weighted sample covariance of the particles about the weighted mean, attitude deviations
// Log(R_mean^T R_i) (body frame, the same convention as the graph's tangent), plus the weighted mean of the
// particles' own position / velocity covariances (rao_blackwellized; law of total covariance).
StateCov particleSpread(const baseline::ParticleFilter& pf, const pipeline::NavState& m) {
  const auto ps = pf.particles();
  const auto w = pf.weights();
  Mat6 c = Mat6::Zero();
  Mat3 cv = Mat3::Zero();
  for (size_t i = 0; i < ps.size(); ++i) {
    Vec6 d;
    d << so3::Log(m.pose.R_world_body.transpose() * ps[i].R), ps[i].p - m.pose.p_body_in_world;
    c += w[i] * d * d.transpose();
    c.block<3, 3>(3, 3) += w[i] * ps[i].P.block<3, 3>(0, 0);
    const Vec3 dv = ps[i].v - m.v_world;
    cv += w[i] * (dv * dv.transpose() + ps[i].P.block<3, 3>(3, 3));
  }
  StateCov out;
  out.pose = c;
  out.vel = cv;
  return out;
}

// The ESKF: its error-state covariance, error state (dp, dv, dtheta_body, dba, dbg) (baseline/eskf.h).
StateCov eskfCovariance(const baseline::Eskf& f) {
  const auto& P = f.covariance();
  StateCov out;
  MatX c(6, 6);
  c.block<3, 3>(0, 0) = P.block<3, 3>(6, 6);
  c.block<3, 3>(0, 3) = P.block<3, 3>(6, 0);
  c.block<3, 3>(3, 0) = P.block<3, 3>(0, 6);
  c.block<3, 3>(3, 3) = P.block<3, 3>(0, 0);
  out.pose = c;
  out.vel = P.block<3, 3>(3, 3);
  return out;
}
}  // namespace

BaselineRos::BaselineRos(ros::NodeHandle& nh, ros::NodeHandle& pnh, const std::string& estimator)
    : node_name_(estimator + "_node") {
  ParamReader r(pnh);
  if (!cfg_.read(r, estimator).empty()) throw std::invalid_argument(r.report());
  est_ = makeFilter();
  odom_pub_ = nh.advertise<nav_msgs::Odometry>(cfg_.odometry_topic, 50);
  if (cfg_.estimator == "pf") particles_pub_ = nh.advertise<geometry_msgs::PoseArray>(cfg_.particles_topic, 10);
  status_pub_ = nh.advertise<diagnostic_msgs::DiagnosticArray>(cfg_.status_topic, 50);
  imu_sub_ = nh.subscribe(cfg_.imu_topic, uint32_t(cfg_.imu_queue_size), &BaselineRos::onImu, this,
                          ros::TransportHints().tcpNoDelay());
  toa_sub_ = nh.subscribe(cfg_.toa_topic, uint32_t(cfg_.toa_queue_size), &BaselineRos::onToa, this,
                          ros::TransportHints().tcpNoDelay());
  imu_watch_ = std::make_unique<TopicWatch>(imu_sub_.getTopic(), cfg_.missing_topic_warn_s);
  toa_watch_ = std::make_unique<TopicWatch>(toa_sub_.getTopic(), cfg_.missing_topic_warn_s);
  if (cfg_.use_ground_truth) {
    gt_in_ = std::make_unique<GroundTruthInput>(nh, cfg_.gt, [this](const StampedPose& p) { onGroundTruth(p); });
    gt_watch_ = std::make_unique<TopicWatch>(cfg_.gt.topic, cfg_.missing_topic_warn_s);
  }
  health_timer_ = nh.createWallTimer(ros::WallDuration(0.5), [this](const ros::WallTimerEvent&) { checkHealth(); });
  ROS_INFO("%s: %zu BSs, epochs at %.1f Hz, init %s, IMU %s, TOA %s, frames %s -> %s", node_name_.c_str(),
           cfg_.input.base_stations.size(), cfg_.input.epoch_rate_hz, cfg_.init.init_mode.c_str(),
           imu_sub_.getTopic().c_str(), toa_sub_.getTopic().c_str(), cfg_.map_frame.c_str(), cfg_.base_frame.c_str());
}

std::unique_ptr<pipeline::StreamEstimator> BaselineRos::makeFilter() const {
  std::unique_ptr<pipeline::StreamEstimator> f;
  if (cfg_.estimator == "pf") f = std::make_unique<baseline::ParticleFilter>(cfg_.pf);
  else f = std::make_unique<baseline::Eskf>(cfg_.eskf);
  const std::string n = node_name_;
  f->setWarningHandler([n](const std::string& w) { ROS_WARN("%s: %s", n.c_str(), w.c_str()); });
  return f;
}

void BaselineRos::warnOnce(const std::string& reason, const std::string& what) {
  if (node_rejects_.add(reason))
    ROS_WARN("%s: %s (%s, %zu so far)", node_name_.c_str(), what.c_str(), reason.c_str(), node_rejects_.count(reason));
}

void BaselineRos::reset(const std::string& why) {
  ROS_WARN("%s: %s: resetting the filter (%zu epochs dropped)", node_name_.c_str(), why.c_str(), online_.size());
  est_ = makeFilter();
  imu_hold_.clear();
  static_window_.clear();
  toa_before_init_.clear();
  first_toa_t_ = -1.0;
  last_toa_t_ = last_imu_t_ = -1e300;
  online_.clear();
  update_ms_.clear();
  ++resets_;
}

void BaselineRos::onGroundTruth(const StampedPose& p) {
  gt_watch_->received();
  if (!gt_.empty() && p.t_s < gt_.back().t_s - cfg_.reset_on_time_jump_s) {
    gt_.clear();
    gt_all_.clear();
  }
  if (!gt_.add(p)) return warnOnce("gt_rejected", "ground-truth pose not after the previous one or not finite: dropped");
  gt_all_.push_back(gt_.back());
  if (!est_->initialized()) tryInitialize();
  else gt_.pruneBefore(gt_.back().t_s - 1.0);
}

void BaselineRos::onImu(const sensor_msgs::ImuConstPtr& m) {
  const ros::WallTime t_cb = ros::WallTime::now();
  last_imu_wall_ = t_cb;
  imu_watch_->received();
  imu_seq_.add(m->header.seq);
  const ImuSample s = fromMsg(*m);
  if (std::isfinite(s.t_s) && s.t_s < last_imu_t_ - cfg_.reset_on_time_jump_s)
    reset("IMU time jumped back by " + std::to_string(last_imu_t_ - s.t_s) + " s (bag restarted?)");
  if (std::isfinite(s.t_s) && s.t_s > last_imu_t_) last_imu_t_ = s.t_s;
  imu_hold_.push_back(s);
  if (!est_->initialized()) {
    if (cfg_.init.init_mode == "static_imu") static_window_.push_back(s);
    while (!imu_hold_.empty() && imu_hold_.front().t_s < last_imu_t_ - 10.0) imu_hold_.pop_front();
    tryInitialize();
  } else {
    release(false);
  }
  imu_cb_max_ms_ = std::max(imu_cb_max_ms_, msSince(t_cb));
}

void BaselineRos::onToa(const toa_imu_localization::ToaRangeArrayConstPtr& m) {
  toa_watch_->received();
  toa_seq_.add(m->header.seq);
  const double t = toSeconds(m->header.stamp);
  if (m->header.frame_id != cfg_.map_frame)
    warnOnce("toa_frame", "TOA frame '" + m->header.frame_id + "' is not the map frame '" + cfg_.map_frame + "' (used as is)");
  if (t < last_toa_t_ - cfg_.reset_on_time_jump_s)
    reset("TOA time jumped back by " + std::to_string(last_toa_t_ - t) + " s (bag restarted?)");
  const auto ranges = fromMsg(*m);
  if (!est_->initialized()) {
    if (first_toa_t_ < 0) first_toa_t_ = t;
    for (const auto& r : ranges) toa_before_init_.push_back(r);
    while (toa_before_init_.size() > 500) toa_before_init_.pop_front();
    tryInitialize();
    return;
  }
  for (const auto& r : ranges) est_->addRange(r);  // rejections are counted by the filter
  last_toa_t_ = std::max(last_toa_t_, t);
  release(false);
}

void BaselineRos::tryInitialize() {
  if (first_toa_t_ < 0 || est_->initialized()) return;
  const InitAttempt a = initialStateFor(cfg_.init, gt_, &toa_before_init_, &static_window_, &first_toa_t_);
  if (!a.warn.empty()) warnOnce(a.warn_reason, a.warn);
  if (!a.ready) return;
  const pipeline::NavState& x0 = a.x0;
  // As estimator_node: the first IMU sample used is the first at or after t0, then the ranges from t0 on.
  while (!imu_hold_.empty() && imu_hold_.front().t_s < x0.t_s) imu_hold_.pop_front();
  est_->initialize(x0);
  ROS_INFO("%s: initialised (%s) at t=%.3f, p = (%.3f, %.3f, %.3f), v = (%.3f, %.3f, %.3f)", node_name_.c_str(),
           cfg_.init.init_mode.c_str(), x0.t_s, x0.pose.p_body_in_world.x(), x0.pose.p_body_in_world.y(),
           x0.pose.p_body_in_world.z(), x0.v_world.x(), x0.v_world.y(), x0.v_world.z());
  const double tol = cfg_.input.range_time_tolerance_s;
  for (const auto& r : toa_before_init_) {
    if (r.t_s < x0.t_s - tol) continue;
    est_->addRange(r);
    last_toa_t_ = std::max(last_toa_t_, r.t_s);
  }
  toa_before_init_.clear();
  static_window_.clear();
  release(false);
}

void BaselineRos::release(bool flush) {
  if (!est_->initialized()) return;
  releaseHeldImu(&imu_hold_, last_toa_t_, last_imu_t_, 1.0 / cfg_.toa_rate_hz, cfg_.toa_wait_s, flush,
                 [this](const ImuSample& s) { process(s); });
}

void BaselineRos::process(const ImuSample& s) {
  for (const auto& u : est_->addImu(s)) {
    online_.push_back(pipeline::toStamped(u.t_s, u.state.pose));
    update_ms_.push_back(u.time_ms);
    publish(u, s);
  }
}

void BaselineRos::publish(const pipeline::StreamUpdate& u, const ImuSample& s) {
  const ros::Time stamp = stampOf(u.t_s);
  const auto& x = u.state;
  StateCov cov;
  if (auto* pf = dynamic_cast<baseline::ParticleFilter*>(est_.get())) cov = particleSpread(*pf, x);
  else if (auto* ek = dynamic_cast<baseline::Eskf*>(est_.get())) cov = eskfCovariance(*ek);
  nav_msgs::Odometry o;
  o.header.stamp = stamp;
  o.header.frame_id = cfg_.map_frame;
  o.child_frame_id = cfg_.base_frame;
  o.pose.pose = toPoseMsg(x.pose);
  toRosPoseCovariance(cov.pose, x.pose.R_world_body, &o.pose.covariance);
  const Mat3& R = x.pose.R_world_body;
  const Vec3 v_body = R.transpose() * x.v_world;
  const Vec3 w_body = s.gyro_radps - x.bias.head<3>();  // the sample that completed the epoch, bias-corrected
  o.twist.twist.linear.x = v_body.x(), o.twist.twist.linear.y = v_body.y(), o.twist.twist.linear.z = v_body.z();
  if (w_body.allFinite())
    o.twist.twist.angular.x = w_body.x(), o.twist.twist.angular.y = w_body.y(), o.twist.twist.angular.z = w_body.z();
  const Mat3 cv = R.transpose() * cov.vel * R;  // twist is in the child (body) frame; angular block not estimated
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) o.twist.covariance[6 * i + j] = cv(i, j);
  odom_pub_.publish(o);
  if (cfg_.publish_tf) tf_.sendTransform(toTransformMsg(pipeline::toStamped(u.t_s, x.pose), cfg_.map_frame, cfg_.base_frame));
  auto* pf = dynamic_cast<baseline::ParticleFilter*>(est_.get());
  if (pf && particles_pub_.getNumSubscribers() > 0) {
    // An evenly strided subsample of at most particles_published particles (after resampling the weights are
    // nearly uniform, so a stride is a fair picture of the cloud).
    const auto ps = pf->particles();
    const size_t stride = std::max<size_t>(1, (ps.size() + size_t(cfg_.particles_published) - 1) / size_t(cfg_.particles_published));
    geometry_msgs::PoseArray a;
    a.header.stamp = stamp;
    a.header.frame_id = cfg_.map_frame;
    for (size_t i = 0; i < ps.size(); i += stride) a.poses.push_back(toPoseMsg(Pose3{ps[i].R, ps[i].p}));
    particles_pub_.publish(a);
  }
  ++updates_published_;
  if (status_pub_.getNumSubscribers() == 0) return;
  diagnostic_msgs::DiagnosticArray d;
  d.header.stamp = stamp;
  diagnostic_msgs::DiagnosticStatus st;
  st.name = node_name_ + ": update";
  st.hardware_id = "toa_imu_localization";
  st.level = u.status == "ok" ? diagnostic_msgs::DiagnosticStatus::OK : diagnostic_msgs::DiagnosticStatus::WARN;
  st.message = u.status;
  auto kv = [&](const std::string& k, const std::string& v) {
    diagnostic_msgs::KeyValue e;
    e.key = k;
    e.value = v;
    st.values.push_back(e);
  };
  kv("num_ranges", std::to_string(u.num_ranges));
  kv("update_ms", std::to_string(u.time_ms));
  kv("rejected_inputs", std::to_string(est_->rejected().total() + node_rejects_.total()));
  for (const auto& c : est_->rejected().counts()) kv("rejected_" + c.first, std::to_string(c.second));
  kv("imu_messages", std::to_string(imu_seq_.messages));
  kv("imu_dropped", std::to_string(imu_seq_.gaps));
  kv("toa_dropped", std::to_string(toa_seq_.gaps));
  kv("imu_held", std::to_string(imu_hold_.size()));
  kv("imu_callback_max_ms", std::to_string(imu_cb_max_ms_));
  for (const auto& e : est_->diagnostics()) kv(e.first, std::to_string(e.second));
  d.status.push_back(st);
  status_pub_.publish(d);
}

void BaselineRos::checkHealth() {
  imu_watch_->check();
  toa_watch_->check();
  if (gt_watch_ && cfg_.init.init_mode == "ground_truth" && !est_->initialized()) gt_watch_->check();
  if (cfg_.exit_when_idle_s > 0 && imu_seq_.messages > 0 && !finished_ &&
      (ros::WallTime::now() - last_imu_wall_).toSec() > cfg_.exit_when_idle_s) {
    ROS_INFO("%s: no IMU for %.1f s: finishing", node_name_.c_str(), cfg_.exit_when_idle_s);
    finish();
    ros::shutdown();
  }
}

pipeline::RunRecord BaselineRos::record() const {
  pipeline::RunRecord rec;
  // A filter has no smoothing: its own estimates are both the final and the online trajectory.
  for (const auto& s : est_->trajectory()) rec.smoothed.push_back(pipeline::toStamped(s.t_s, s.pose));
  rec.online = online_;
  rec.groundtruth = gt_all_;
  rec.update_ms = update_ms_;
  rec.rejected = est_->rejected().counts();
  for (const auto& kv : node_rejects_.counts()) rec.rejected["node_" + kv.first] = kv.second;
  rec.extra["imu_messages"] = double(imu_seq_.messages);
  rec.extra["toa_messages"] = double(toa_seq_.messages);
  rec.extra["imu_dropped"] = double(imu_seq_.gaps);
  rec.extra["toa_dropped"] = double(toa_seq_.gaps);
  rec.extra["resets"] = double(resets_);
  rec.extra["imu_callback_max_ms"] = imu_cb_max_ms_;
  for (const auto& kv : est_->diagnostics()) rec.extra[cfg_.estimator + "_" + kv.first] = kv.second;
  return rec;
}

void BaselineRos::finish() {
  if (finished_) return;
  finished_ = true;
  release(true);
  if (!est_->initialized()) {
    std::printf("%s: finished without initialising (IMU %zu, TOA %zu messages received)\n", node_name_.c_str(),
                imu_seq_.messages, toa_seq_.messages);
    std::fflush(stdout);
    return;
  }
  est_->finish();
  const auto rec = record();
  pipeline::RunSummary s;
  try {
    s = cfg_.output_dir.empty() ? pipeline::summarize(rec) : pipeline::writeRunReport(cfg_.output_dir, rec);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: cannot write the outputs: %s\n", node_name_.c_str(), e.what());
    s = pipeline::summarize(rec);
  }
  std::printf("%s: %zu epochs; IMU %zu msgs (%zu dropped), TOA %zu msgs (%zu dropped), %zu rejected inputs, %zu resets\n",
              node_name_.c_str(), online_.size(), imu_seq_.messages, imu_seq_.gaps, toa_seq_.messages, toa_seq_.gaps,
              est_->rejected().total(), resets_);
  std::printf("%s: update time median %.3f ms, p95 %.3f ms, max %.3f ms\n", node_name_.c_str(), s.timing_median_ms,
              s.timing_p95_ms, s.timing_max_ms);
  if (s.has_ate)
    std::printf("%s: ATE %.4f m  (E_x %.4f  E_y %.4f  E_z %.4f)\n", node_name_.c_str(), s.ate_online_m,
                s.rmse_xyz_online_m.x(), s.rmse_xyz_online_m.y(), s.rmse_xyz_online_m.z());
  if (!cfg_.output_dir.empty())
    std::printf("%s: trajectory %s/online_tum.txt (= smoothed_tum.txt), metrics.json\n", node_name_.c_str(),
                cfg_.output_dir.c_str());
  std::fflush(stdout);
}

}  // namespace ros_layer
}  // namespace til
