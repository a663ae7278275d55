#include "toa_imu_localization/ros/estimator_ros.h"

#include <nav_msgs/Odometry.h>
#include <visualization_msgs/MarkerArray.h>

#include <cstdio>
#include <stdexcept>

#include "toa_imu_localization/pipeline/offline_run.h"
#include "toa_imu_localization/ros/conversions.h"
#include "toa_imu_localization/ros/node_common.h"
#include "toa_imu_localization/ros/visualization.h"

namespace til {
namespace ros_layer {


EstimatorRos::EstimatorRos(ros::NodeHandle& nh, ros::NodeHandle& pnh) {
  ParamReader r(pnh);
  if (!cfg_.read(r).empty()) throw std::invalid_argument(r.report());
  est_ = std::make_unique<pipeline::Estimator>(cfg_.estimator);
  est_->setWarningHandler([](const std::string& w) { ROS_WARN("estimator: %s", w.c_str()); });
  odom_pub_ = nh.advertise<nav_msgs::Odometry>(cfg_.odometry_topic, 200);
  path_pub_ = nh.advertise<nav_msgs::Path>(cfg_.path_topic, 2, true);
  gt_path_pub_ = nh.advertise<nav_msgs::Path>(cfg_.gt_path_topic, 2, true);
  marker_pub_ = nh.advertise<visualization_msgs::MarkerArray>(cfg_.markers_topic, 20);
  status_pub_ = nh.advertise<diagnostic_msgs::DiagnosticArray>(cfg_.status_topic, 50);
  imu_sub_ = nh.subscribe(cfg_.imu_topic, uint32_t(cfg_.imu_queue_size), &EstimatorRos::onImu, this,
                          ros::TransportHints().tcpNoDelay());
  toa_sub_ = nh.subscribe(cfg_.toa_topic, uint32_t(cfg_.toa_queue_size), &EstimatorRos::onToa, this,
                          ros::TransportHints().tcpNoDelay());
  imu_watch_ = std::make_unique<TopicWatch>(imu_sub_.getTopic(), cfg_.missing_topic_warn_s);
  toa_watch_ = std::make_unique<TopicWatch>(toa_sub_.getTopic(), cfg_.missing_topic_warn_s);
  if (cfg_.use_ground_truth) {
    gt_in_ = std::make_unique<GroundTruthInput>(nh, cfg_.gt, [this](const StampedPose& p) { onGroundTruth(p); });
    gt_watch_ = std::make_unique<TopicWatch>(cfg_.gt.topic, cfg_.missing_topic_warn_s);
  }
  path_timer_ = nh.createTimer(ros::Duration(1.0 / cfg_.path_rate_hz), [this](const ros::TimerEvent&) { publishPath(); });
  health_timer_ = nh.createWallTimer(ros::WallDuration(0.5), [this](const ros::WallTimerEvent&) { checkHealth(); });
  ROS_INFO("estimator_node: %zu BSs, nodes at %.1f Hz, init %s, IMU %s, TOA %s, frames %s -> %s",
           cfg_.estimator.base_stations.size(), cfg_.estimator.node_rate_hz, cfg_.init.init_mode.c_str(),
           imu_sub_.getTopic().c_str(), toa_sub_.getTopic().c_str(), cfg_.map_frame.c_str(), cfg_.base_frame.c_str());
}

void EstimatorRos::warnOnce(const std::string& reason, const std::string& what) {
  if (node_rejects_.add(reason))
    ROS_WARN("estimator_node: %s (%s, %zu so far)", what.c_str(), reason.c_str(), node_rejects_.count(reason));
}

void EstimatorRos::reset(const std::string& why) {
  ROS_WARN("estimator_node: %s: resetting the estimator (%zu nodes dropped)", why.c_str(), est_->numNodes());
  est_ = std::make_unique<pipeline::Estimator>(cfg_.estimator);
  est_->setWarningHandler([](const std::string& w) { ROS_WARN("estimator: %s", w.c_str()); });
  imu_hold_.clear();
  static_window_.clear();
  toa_before_init_.clear();
  first_toa_t_ = -1.0;
  last_toa_t_ = last_imu_t_ = -1e300;
  newest_cov_ = MatX();
  latest_ranges_.clear();
  online_.clear();
  update_ms_.clear();
  ++resets_;
}

void EstimatorRos::onGroundTruth(const StampedPose& p) {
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

void EstimatorRos::onImu(const sensor_msgs::ImuConstPtr& m) {
  const ros::WallTime t_cb = ros::WallTime::now();
  last_imu_wall_ = t_cb;
  imu_watch_->received();
  ++imu_msgs_;
  if (have_imu_seq_ && m->header.seq > last_imu_seq_ + 1) imu_seq_gaps_ += m->header.seq - last_imu_seq_ - 1;
  last_imu_seq_ = m->header.seq;
  have_imu_seq_ = true;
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
  const double ms = msSince(t_cb);
  imu_cb_total_ms_ += ms;
  imu_cb_max_ms_ = std::max(imu_cb_max_ms_, ms);
}

void EstimatorRos::onToa(const toa_imu_localization::ToaRangeArrayConstPtr& m) {
  toa_watch_->received();
  ++toa_msgs_;
  if (have_toa_seq_ && m->header.seq > last_toa_seq_ + 1) toa_seq_gaps_ += m->header.seq - last_toa_seq_ - 1;
  last_toa_seq_ = m->header.seq;
  have_toa_seq_ = true;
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
  latest_ranges_.clear();
  for (const auto& r : ranges)
    if (est_->addRange(r)) latest_ranges_.push_back(r);
  last_toa_t_ = std::max(last_toa_t_, t);
  release(false);
}

void EstimatorRos::tryInitialize() {
  if (first_toa_t_ < 0 || est_->initialized()) return;
  const double tol = cfg_.estimator.range_time_tolerance_s;
  const InitAttempt a = initialStateFor(cfg_.init, gt_, &toa_before_init_, &static_window_, &first_toa_t_);
  if (!a.warn.empty()) warnOnce(a.warn_reason, a.warn);
  if (!a.ready) return;
  const pipeline::NavState& x0 = a.x0;
  est_->recordIntervals(cfg_.write_problem);
  est_->initialize(x0);
  first_toa_t_ = x0.t_s;
  ROS_INFO("estimator_node: initialised (%s) at t=%.3f, p = (%.3f, %.3f, %.3f), v = (%.3f, %.3f, %.3f)",
           cfg_.init.init_mode.c_str(), x0.t_s, x0.pose.p_body_in_world.x(), x0.pose.p_body_in_world.y(),
           x0.pose.p_body_in_world.z(), x0.v_world.x(), x0.v_world.y(), x0.v_world.z());
  // Same order as the offline runner: the first IMU sample used is the first at or after t0.
  while (!imu_hold_.empty() && imu_hold_.front().t_s < x0.t_s) imu_hold_.pop_front();
  for (const auto& r : toa_before_init_) {
    if (r.t_s < x0.t_s - tol) continue;  // epochs before the start are not part of this run
    est_->addRange(r);
    last_toa_t_ = std::max(last_toa_t_, r.t_s);
  }
  toa_before_init_.clear();
  static_window_.clear();
  release(false);
}

void EstimatorRos::release(bool flush) {
  if (!est_->initialized()) return;
  releaseHeldImu(&imu_hold_, last_toa_t_, last_imu_t_, 1.0 / cfg_.toa_rate_hz, cfg_.toa_wait_s, flush,
                 [this](const ImuSample& s) { process(s); });
}

void EstimatorRos::process(const ImuSample& s) {
  const auto updates = est_->addImu(s);
  for (const auto& u : updates) {
    online_.push_back(pipeline::toStamped(u.t_s, u.newest.pose));
    update_ms_.push_back(u.time_ms);
    newest_cov_ = est_->newestPoseCovariance();
    publishStatus(u);
    if (u.num_ranges > 0 || !latest_ranges_.empty()) publishMarkers(stampOf(u.t_s));
  }
  if (std::isfinite(s.t_s) && s.gyro_radps.allFinite() && s.acc_mps2.allFinite()) publishOdometry(s);
}

void EstimatorRos::publishOdometry(const ImuSample& s) {
  const auto x = est_->propagated();
  if (!x) return;
  nav_msgs::Odometry o;
  o.header.stamp = stampOf(x->t_s);
  o.header.frame_id = cfg_.map_frame;
  o.child_frame_id = cfg_.base_frame;
  o.pose.pose = toPoseMsg(x->pose);
  toRosPoseCovariance(newest_cov_, x->pose.R_world_body, &o.pose.covariance);
  const Vec3 v_body = x->pose.R_world_body.transpose() * x->v_world;
  const Vec3 w_body = s.gyro_radps - x->bias.head<3>();
  o.twist.twist.linear.x = v_body.x(), o.twist.twist.linear.y = v_body.y(), o.twist.twist.linear.z = v_body.z();
  o.twist.twist.angular.x = w_body.x(), o.twist.twist.angular.y = w_body.y(), o.twist.twist.angular.z = w_body.z();
  o.twist.covariance[0] = -1.0;  // not estimated as a marginal here
  odom_pub_.publish(o);
  if (cfg_.publish_tf)
    tf_.sendTransform(toTransformMsg(pipeline::toStamped(x->t_s, x->pose), cfg_.map_frame, cfg_.base_frame));
}

void EstimatorRos::publishMarkers(const ros::Time& stamp) {
  if (marker_pub_.getNumSubscribers() == 0) return;
  auto ma = baseStationMarkers(cfg_.estimator.base_stations, cfg_.map_frame, stamp);
  const auto x = est_->propagated();
  if (!x) return;
  const Vec3 p_ant = x->pose.p_body_in_world + x->pose.R_world_body * cfg_.estimator.lever_arm_body_m;
  std::vector<RangeRay> rays;
  for (const auto& r : latest_ranges_)
    for (const auto& b : cfg_.estimator.base_stations)
      if (b.id == r.bs_id) {
        const double sigma = std::max(r.sigma_m, cfg_.estimator.range_sigma_floor_m);
        rays.push_back({b.p_in_world, (r.range_m - (p_ant - b.p_in_world).norm()) / sigma});
      }
  ma.markers.push_back(rangeRayMarker(p_ant, rays, cfg_.map_frame, stamp));
  ma.markers.push_back(covarianceMarker(x->pose.p_body_in_world, positionCovariance(newest_cov_),
                                        cfg_.covariance_sigma_scale, cfg_.map_frame, stamp));
  marker_pub_.publish(ma);
}

void EstimatorRos::publishStatus(const pipeline::NodeUpdate& u) {
  if (status_pub_.getNumSubscribers() == 0) return;
  diagnostic_msgs::DiagnosticArray d;
  d.header.stamp = stampOf(u.t_s);
  diagnostic_msgs::DiagnosticStatus st;
  st.name = "estimator_node: update";
  st.hardware_id = "toa_imu_localization";
  const auto status = u.result.status;
  st.level = status == backend::UpdateStatus::kOk ? diagnostic_msgs::DiagnosticStatus::OK
             : status == backend::UpdateStatus::kDamped ? diagnostic_msgs::DiagnosticStatus::WARN
                                                        : diagnostic_msgs::DiagnosticStatus::ERROR;
  st.message = backend::toString(status);
  auto kv = [&](const std::string& k, const std::string& v) {
    diagnostic_msgs::KeyValue x;
    x.key = k;
    x.value = v;
    st.values.push_back(x);
  };
  kv("node", std::to_string(u.node));
  kv("num_ranges", std::to_string(u.num_ranges));
  kv("update_ms", std::to_string(u.time_ms));
  kv("relinearized_variables", std::to_string(u.result.relinearized_variables));
  kv("reeliminated_groups", std::to_string(u.result.reeliminated_groups));
  kv("rejected_inputs", std::to_string(est_->rejected().total()));
  kv("imu_messages", std::to_string(imu_msgs_));
  kv("imu_dropped", std::to_string(imu_seq_gaps_));
  kv("toa_dropped", std::to_string(toa_seq_gaps_));
  kv("imu_held", std::to_string(imu_hold_.size()));
  kv("imu_callback_max_ms", std::to_string(imu_cb_max_ms_));
  d.status.push_back(st);
  status_pub_.publish(d);
}

void EstimatorRos::publishPath() {
  if (est_->initialized() && path_pub_.getNumSubscribers() > 0) {
    nav_msgs::Path p;
    p.header.frame_id = cfg_.map_frame;
    for (const auto& s : est_->smoothed()) {
      geometry_msgs::PoseStamped ps;
      ps.header.stamp = stampOf(s.t_s);
      ps.header.frame_id = cfg_.map_frame;
      ps.pose = toPoseMsg(s.pose);
      p.poses.push_back(ps);
    }
    if (!p.poses.empty()) p.header.stamp = p.poses.back().header.stamp;
    path_pub_.publish(p);
  }
  if (!gt_all_.empty() && gt_path_pub_.getNumSubscribers() > 0) {
    nav_msgs::Path p;
    p.header.frame_id = cfg_.map_frame;
    double last = -1e300;
    for (const auto& s : gt_all_) {
      if (s.t_s - last < 0.1 - 1e-6) continue;  // 10 Hz is plenty for display
      last = s.t_s;
      geometry_msgs::PoseStamped ps;
      ps.header.stamp = stampOf(s.t_s);
      ps.header.frame_id = cfg_.map_frame;
      ps.pose = toPoseMsg(pipeline::toPose3(s));
      p.poses.push_back(ps);
    }
    p.header.stamp = p.poses.back().header.stamp;
    gt_path_pub_.publish(p);
  }
}

void EstimatorRos::checkHealth() {
  imu_watch_->check();
  toa_watch_->check();
  if (gt_watch_ && (cfg_.init.init_mode == "ground_truth" && !est_->initialized())) gt_watch_->check();
  if (cfg_.exit_when_idle_s > 0 && imu_msgs_ > 0 && !finished_ &&
      (ros::WallTime::now() - last_imu_wall_).toSec() > cfg_.exit_when_idle_s) {
    ROS_INFO("estimator_node: no IMU for %.1f s: finishing", cfg_.exit_when_idle_s);
    finish();
    ros::shutdown();
  }
}

pipeline::RunRecord EstimatorRos::record() {
  pipeline::RunRecord rec;
  for (const auto& s : est_->smoothed()) rec.smoothed.push_back(pipeline::toStamped(s.t_s, s.pose));
  rec.online = online_;
  rec.groundtruth = gt_all_;
  rec.update_ms = update_ms_;
  rec.rejected = est_->rejected().counts();
  for (const auto& kv : node_rejects_.counts()) rec.rejected["node_" + kv.first] = kv.second;
  rec.extra["imu_messages"] = double(imu_msgs_);
  rec.extra["toa_messages"] = double(toa_msgs_);
  rec.extra["imu_dropped"] = double(imu_seq_gaps_);
  rec.extra["toa_dropped"] = double(toa_seq_gaps_);
  rec.extra["resets"] = double(resets_);
  rec.extra["imu_callback_max_ms"] = imu_cb_max_ms_;
  rec.extra["imu_callback_mean_ms"] = imu_msgs_ ? imu_cb_total_ms_ / double(imu_msgs_) : 0.0;
  return rec;
}

void EstimatorRos::finish() {
  if (finished_) return;
  finished_ = true;
  release(true);
  if (!est_->initialized()) {
    std::printf("estimator_node: finished without initialising (IMU %zu, TOA %zu messages received)\n", imu_msgs_, toa_msgs_);
    std::fflush(stdout);
    return;
  }
  if (cfg_.write_problem && !cfg_.output_dir.empty()) {
    try {
      pipeline::writeProblem(cfg_.output_dir + "/problem", *est_);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "estimator_node: cannot write the problem: %s\n", e.what());
    }
  }
  const int it = est_->smoother().refine(cfg_.final_refine_iterations);
  const auto rec = record();
  pipeline::RunSummary s;
  try {
    s = cfg_.output_dir.empty() ? pipeline::summarize(rec) : pipeline::writeRunReport(cfg_.output_dir, rec);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "estimator_node: cannot write the outputs: %s\n", e.what());
    s = pipeline::summarize(rec);
  }
  std::printf("estimator_node: %zu nodes, %zu range factors, %d refinement iterations; IMU %zu msgs (%zu dropped), "
              "TOA %zu msgs (%zu dropped), %zu rejected inputs, %zu resets\n",
              est_->numNodes(), est_->attachedRanges().size(), it, imu_msgs_, imu_seq_gaps_, toa_msgs_, toa_seq_gaps_,
              est_->rejected().total(), resets_);
  std::printf("estimator_node: update time median %.3f ms, p95 %.3f ms, max %.3f ms; IMU callback max %.3f ms\n",
              s.timing_median_ms, s.timing_p95_ms, s.timing_max_ms, imu_cb_max_ms_);
  if (s.has_ate)
    std::printf("ATE smoothed %.4f m  (E_x %.4f  E_y %.4f  E_z %.4f)\nATE online   %.4f m  (E_x %.4f  E_y %.4f  E_z %.4f)\n",
                s.ate_smoothed_m, s.rmse_xyz_smoothed_m.x(), s.rmse_xyz_smoothed_m.y(), s.rmse_xyz_smoothed_m.z(),
                s.ate_online_m, s.rmse_xyz_online_m.x(), s.rmse_xyz_online_m.y(), s.rmse_xyz_online_m.z());
  if (!cfg_.output_dir.empty())
    std::printf("trajectories: %s/smoothed_tum.txt %s/online_tum.txt (metrics.json, timing.json, groundtruth_tum.txt)\n",
                cfg_.output_dir.c_str(), cfg_.output_dir.c_str());
  std::fflush(stdout);
}

}  // namespace ros_layer
}  // namespace til
