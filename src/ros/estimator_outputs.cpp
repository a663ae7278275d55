// The estimator-specific publications of EstimatorNode: the graph's (odometry at IMU rate propagated from the
// newest node, the smoothed path, the ground-truth path, markers) and the filters' (odometry per epoch, the PF's
// particle cloud).
#include <geometry_msgs/PoseArray.h>
#include <nav_msgs/Odometry.h>
#include <nav_msgs/Path.h>
#include <visualization_msgs/MarkerArray.h>

#include <mutex>

#include "toa_imu_localization/estimation/eskf.h"
#include "toa_imu_localization/estimation/particle_filter.h"
#include "toa_imu_localization/estimation/problem_writer.h"
#include "toa_imu_localization/estimation/stream_estimators.h"
#include "toa_imu_localization/ros/conversions.h"
#include "toa_imu_localization/ros/estimator_node.h"
#include "toa_imu_localization/ros/visualization.h"

namespace til {
namespace ros_layer {

namespace {

// Odometry of a state: pose with its tangent covariance, body-frame twist (angular rate bias-corrected), the
// velocity covariance rotated into the body frame when known.
nav_msgs::Odometry odometryMsg(const EstimatorNodeConfig& cfg, const NavState& x, double t_s, const Vec3& gyro,
                            const MatX& pose_cov, const Mat3& vel_cov) {
  nav_msgs::Odometry o;
  o.header.stamp = stampOf(t_s);
  o.header.frame_id = cfg.map_frame;
  o.child_frame_id = cfg.base_frame;
  o.pose.pose = toPoseMsg(x.pose);
  toRosPoseCovariance(pose_cov, x.pose.R_world_body, &o.pose.covariance);
  const Mat3& R = x.pose.R_world_body;
  const Vec3 v_body = R.transpose() * x.v_world;
  const Vec3 w_body = gyro - x.bias.head<3>();
  o.twist.twist.linear.x = v_body.x(), o.twist.twist.linear.y = v_body.y(), o.twist.twist.linear.z = v_body.z();
  if (w_body.allFinite())
    o.twist.twist.angular.x = w_body.x(), o.twist.twist.angular.y = w_body.y(), o.twist.twist.angular.z = w_body.z();
  if (vel_cov.allFinite()) {
    const Mat3 cv = R.transpose() * vel_cov * R;  // the twist is in the child (body) frame
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) o.twist.covariance[6 * i + j] = cv(i, j);
  } else {
    o.twist.covariance[0] = -1.0;  // not estimated
  }
  return o;
}

}  // namespace

class GraphOutputs : public EstimatorOutputs {
 public:
  GraphOutputs(EstimatorNode& n, ros::NodeHandle& nh) : n_(n), cfg_(n.cfg_) {
    odom_pub_ = nh.advertise<nav_msgs::Odometry>(cfg_.odometry_topic, 200);
    path_pub_ = nh.advertise<nav_msgs::Path>(cfg_.path_topic, 2, true);
    gt_path_pub_ = nh.advertise<nav_msgs::Path>(cfg_.gt_path_topic, 2, true);
    marker_pub_ = nh.advertise<visualization_msgs::MarkerArray>(cfg_.markers_topic, 20);
  }
  std::shared_ptr<StreamEstimator> make() override {
    graph_.reset(static_cast<pipeline::GraphStreamEstimator*>(pipeline::makeEstimator("graph", cfg_.est).release()));
    graph_->estimator().recordIntervals(cfg_.write_problem);
    cov_ = MatX();
    return graph_;
  }
  // Worker thread: markers, and the paths every 1 / path_rate_hz of estimator time.
  void update(const StreamUpdate& u, const Epoch& e) override {
    if (!e.ranges.empty()) ranges_ = e.ranges;
    if (marker_pub_.getNumSubscribers() > 0 && (u.num_ranges > 0 || !ranges_.empty())) {
      cov_ = n_.seq_->sequencer().estimator().poseCovariance();  // a heading search: its best hypothesis
      publishMarkers(u);
    }
    if (u.t_s - n_.last_path_t_ >= 1.0 / cfg_.path_rate_hz - 1e-9) {
      n_.last_path_t_ = u.t_s;
      publishPaths();
    }
  }
  bool imuRateOdometry() const override { return true; }
  bool lastOdometry(nav_msgs::Odometry* o, Vec6* bias) const override {
    std::lock_guard<std::mutex> l(last_mu_);
    if (!have_last_) return false;
    *o = last_;
    *bias = last_bias_;
    return true;
  }
  // Input thread: the sample's odometry as it arrives (pipeline::ImuOdometry), with the propagated covariance.
  void odometry(const pipeline::OdometryOutput& o) override {
    const NavState& x = o.state;
    MatX pc;
    Mat3 vc = Mat3::Constant(NAN);
    if (o.has_cov) pc = o.pose_cov, vc = o.vel_cov;
    const nav_msgs::Odometry msg = odometryMsg(cfg_, x, x.t_s, o.gyro_radps + x.bias.head<3>(), pc, vc);
    odom_pub_.publish(msg);
    {
      std::lock_guard<std::mutex> l(last_mu_);
      last_ = msg;
      last_bias_ = x.bias;
      have_last_ = true;
    }
    if (cfg_.publish_tf)
      n_.tf_.sendTransform(toTransformMsg(pipeline::toStamped(x.t_s, x.pose), cfg_.map_frame, cfg_.base_frame));
  }
  void retune() override {
    // Worker thread (EstimatorNode::applyParams); cfg_ holds validated values (ros/reconfigure.h). The paths follow
    // the new path_rate_hz at their next update.
    if (pipeline::GraphStreamEstimator* g = active()) g->estimator().retune(cfg_.est.graph);
  }
  void finish() override {
    pipeline::GraphStreamEstimator* g = active();
    if (!cfg_.write_problem || cfg_.output_dir.empty() || !g || !g->initialized()) return;
    pipeline::writeProblem(cfg_.output_dir + "/problem", g->estimator());
  }

 private:
  // The graph that gives the outputs: the sequencer's estimator, or a heading search's current best hypothesis
  // (graph_ is the one built last).
  pipeline::GraphStreamEstimator* active() {
    if (!n_.seq_) return graph_.get();
    auto* g = dynamic_cast<pipeline::GraphStreamEstimator*>(&n_.seq_->sequencer().estimator().active());
    return g ? g : graph_.get();
  }
  void publishMarkers(const StreamUpdate& u) {
    const ros::Time stamp = stampOf(u.t_s);
    const auto& bss = cfg_.est.graph.base_stations;
    auto ma = baseStationMarkers(bss, cfg_.map_frame, stamp);
    const auto& x = u.state;
    const Vec3 p_ant = x.pose.p_body_in_world + x.pose.R_world_body * cfg_.est.graph.lever_arm_body_m;
    std::vector<RangeRay> rays;
    if (!u.innovations.empty()) {
      // Each range of the update by how the estimator treated it (its innovations): used, down-weighted by the
      // kernel (|z| beyond its threshold), or rejected by the gate. A TDOA is drawn to its station.
      const bool kernel = cfg_.est.graph.range_robust_kernel != "none";
      for (const auto& in : u.innovations)
        for (const auto& b : bss)
          if (b.id == in.bs_id) {
            RangeRay ray{b.p_in_world, in.z};
            ray.use = !in.used ? RangeRay::Use::kRejected
                      : kernel && std::abs(in.z) > cfg_.est.graph.range_robust_threshold ? RangeRay::Use::kDownweighted
                                                                                     : RangeRay::Use::kUsed;
            rays.push_back(ray);
          }
    } else {
      for (const auto& r : ranges_)
        for (const auto& b : bss)
          if (b.id == r.bs_id && r.type != MeasurementType::kTdoa)
            rays.push_back({b.p_in_world, (r.range_m - (p_ant - b.p_in_world).norm()) / r.sigma_m});
    }
    ma.markers.push_back(rangeRayMarker(p_ant, rays, cfg_.map_frame, stamp));
    const pipeline::InputSequencer& seq = n_.seq_->sequencer();
    if (!seq.integrity().empty()) {
      const pipeline::IntegrityState st = seq.integrityState();
      ma.markers.push_back(statusTextMarker(x.pose.p_body_in_world, std::string("integrity: ") + pipeline::toString(st),
                                            int(st), cfg_.map_frame, stamp));
    }
    ma.markers.push_back(covarianceMarker(x.pose.p_body_in_world, positionCovariance(cov_), cfg_.covariance_sigma_scale,
                                          cfg_.map_frame, stamp));
    marker_pub_.publish(ma);
  }
  static void append(nav_msgs::Path* p, double t, const Pose3& pose, const std::string& frame) {
    geometry_msgs::PoseStamped ps;
    ps.header.stamp = stampOf(t);
    ps.header.frame_id = frame;
    ps.pose = toPoseMsg(pose);
    p->poses.push_back(ps);
    p->header.stamp = ps.header.stamp;
  }
  // Worker thread (the sequencer is the worker's).
  void publishPaths() {
    const pipeline::InputSequencer& seq = n_.seq_->sequencer();
    if (seq.initialized() && path_pub_.getNumSubscribers() > 0) {
      nav_msgs::Path p;
      p.header.frame_id = cfg_.map_frame;
      for (const auto& s : seq.trajectory()) append(&p, s.t_s, s.pose, cfg_.map_frame);
      path_pub_.publish(p);
    }
    const auto& gt = seq.groundTruth();
    if (!gt.empty() && gt_path_pub_.getNumSubscribers() > 0) {
      nav_msgs::Path p;
      p.header.frame_id = cfg_.map_frame;
      double last = -1e300;
      for (const auto& s : gt) {
        if (s.t_s - last < 0.1 - 1e-6) continue;  // 10 Hz is plenty for display
        last = s.t_s;
        append(&p, s.t_s, pipeline::toPose3(s), cfg_.map_frame);
      }
      gt_path_pub_.publish(p);
    }
  }

  EstimatorNode& n_;
  const EstimatorNodeConfig& cfg_;
  std::shared_ptr<pipeline::GraphStreamEstimator> graph_;
  ros::Publisher odom_pub_, path_pub_, gt_path_pub_, marker_pub_;
  MatX cov_;
  std::vector<RangeMeasurement> ranges_;
  mutable std::mutex last_mu_;  // the last odometry (input thread writes, the services read)
  nav_msgs::Odometry last_;
  Vec6 last_bias_ = Vec6::Zero();
  bool have_last_ = false;
};

class FilterOutputs : public EstimatorOutputs {
 public:
  FilterOutputs(EstimatorNode& n, ros::NodeHandle& nh) : n_(n), cfg_(n.cfg_) {
    odom_pub_ = nh.advertise<nav_msgs::Odometry>(cfg_.odometry_topic, 50);
    if (cfg_.estimator == "pf") particles_pub_ = nh.advertise<geometry_msgs::PoseArray>(cfg_.particles_topic, 10);
  }
  std::shared_ptr<StreamEstimator> make() override {
    est_ = pipeline::makeEstimator(cfg_.estimator, cfg_.est);
    pf_ = std::dynamic_pointer_cast<baseline::ParticleFilter>(est_);
    return est_;
  }
  void update(const StreamUpdate& u, const Epoch& e) override {
    // Angular rate: the sample held over the end of the epoch's interval.
    const Vec3 gyro = e.imu.empty() ? Vec3::Constant(NAN) : e.imu.back().gyro;
    // The sequencer's estimator: a heading search answers with its best hypothesis (est_ is the one built last).
    const StreamEstimator& est = n_.seq_->sequencer().estimator();
    odom_pub_.publish(odometryMsg(cfg_, u.state, u.t_s, gyro, est.poseCovariance(), est.velocityCovariance()));
    if (cfg_.publish_tf)
      n_.tf_.sendTransform(toTransformMsg(pipeline::toStamped(u.t_s, u.state.pose), cfg_.map_frame, cfg_.base_frame));
    if (pf_ && particles_pub_.getNumSubscribers() > 0) {
      // An evenly strided subsample of at most particles_published particles (after resampling the weights are
      // nearly uniform, so a stride is a fair picture of the cloud).
      const auto* pf = dynamic_cast<const baseline::ParticleFilter*>(&est.active());
      const auto ps = pf ? pf->particles() : pf_->particles();
      const size_t k = size_t(cfg_.particles_published);
      const size_t stride = std::max<size_t>(1, (ps.size() + k - 1) / k);
      geometry_msgs::PoseArray a;
      a.header.stamp = stampOf(u.t_s);
      a.header.frame_id = cfg_.map_frame;
      for (size_t i = 0; i < ps.size(); i += stride) a.poses.push_back(toPoseMsg(Pose3{ps[i].R, ps[i].p}));
      particles_pub_.publish(a);
    }
  }

 private:
  EstimatorNode& n_;
  const EstimatorNodeConfig& cfg_;
  std::shared_ptr<StreamEstimator> est_;
  std::shared_ptr<baseline::ParticleFilter> pf_;
  ros::Publisher odom_pub_, particles_pub_;
};

std::unique_ptr<EstimatorOutputs> makeOutputs(EstimatorNode& node, ros::NodeHandle& nh) {
  if (node.cfg_.estimator == "graph") return std::make_unique<GraphOutputs>(node, nh);
  return std::make_unique<FilterOutputs>(node, nh);
}

}  // namespace ros_layer
}  // namespace til
