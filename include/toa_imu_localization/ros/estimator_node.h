/// @file estimator_node.h
/// @brief estimator_node, pf_node and eskf_node: /imu0 + /toa (+ ground truth for initialisation and metrics) ->
///        pipeline::InputSequencer -> a StreamEstimator (the graph, the particle filter or the ESKF, the classes the
///        offline runner drives) -> odometry, tf, per-update status, and at shutdown the trajectories and
///        metrics.json. The callbacks only convert messages and feed the sequencer; what differs between the
///        estimators plugs in as an EstimatorOutputs (graph: odometry at IMU rate, smoothed path, markers; filters:
///        odometry per epoch, and the particle cloud for the PF).
///
/// Threads (pipeline::AsyncSequencer): the ROS callbacks (one spinner thread) only convert and queue; the IMU
/// callback also publishes the graph's odometry for its sample at once (pipeline::ImuOdometry, propagated from the
/// newest smoother estimate). A worker thread owns the sequencer and the estimator: it runs the updates and the
/// per-update publications (EstimatorOutputs::update, status, paths, markers). The node's counters shared by both
/// are under stats_mu_, the odometry record under odom_mu_.
///
/// Failures: an exception from the estimator is counted (run.errors in metrics.json, "errors" in the status) and
/// the estimator restarts from its last good state; past max_recoveries, or on any other exception in a callback,
/// the node writes its outputs and shuts down. finish() always writes the outputs; its return value is the exit
/// code (0 only when no failure happened).
#pragma once

#include <geometry_msgs/PoseWithCovarianceStamped.h>
#include <nav_msgs/Odometry.h>
#include <ros/callback_queue.h>
#include <ros/ros.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/Range.h>
#include <std_srvs/Trigger.h>
#include <tf2_ros/transform_broadcaster.h>

#include <atomic>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "toa_imu_localization/GetState.h"
#include "toa_imu_localization/SetPose.h"
#include "toa_imu_localization/ToaRangeArray.h"
#include "toa_imu_localization/input/async_sequencer.h"
#include "toa_imu_localization/eval/run_report.h"
#include "toa_imu_localization/ros/ground_truth_input.h"
#include "toa_imu_localization/ros/conversions.h"
#include "toa_imu_localization/ros/node_config.h"

namespace til {
namespace ros_layer {

/// The estimator-specific publications.
class EstimatorOutputs {
 public:
  virtual ~EstimatorOutputs() = default;
  /// A fresh estimator (first use, time-jump reset, restart after a failure).
  virtual std::shared_ptr<StreamEstimator> make() = 0;
  /// After each estimator update (e: the epoch it processed). Worker thread.
  virtual void update(const StreamUpdate& u, const Epoch& e) = 0;
  /// True: odometry() publishes each IMU sample's odometry (and the node records it).
  virtual bool imuRateOdometry() const { return false; }
  /// The odometry of an IMU sample as it arrives. Input (callback) thread.
  virtual void odometry(const pipeline::OdometryOutput&) {}
  /// The last odometry published and the bias it was propagated with (false: none). Any thread.
  virtual bool lastOdometry(nav_msgs::Odometry*, Vec6*) const { return false; }
  /// At shutdown, before the report (e.g. the graph's problem dump).
  virtual void finish() {}
  /// After EstimatorNode::applyParams() changed the node's config: apply it to the running estimator and timers.
  virtual void retune() {}
};

class EstimatorNode {
 public:
  /// estimator: graph | pf | eskf. Throws std::invalid_argument with every parameter problem listed.
  EstimatorNode(ros::NodeHandle& nh, ros::NodeHandle& pnh, const std::string& estimator);
  ~EstimatorNode();
  /// Outputs (output_dir) and a summary on stdout; idempotent. Returns the exit code: 0, or 1 after a failure.
  int finish();
  /// From the thread that runs the callbacks (ros::spin), before it does: whether it may take
  /// callback_realtime_priority (said once when it may not). The IMU callback then takes it while the IMU arrives at
  /// real time (pacePriority); threads started before (the worker, roscpp's, the operation services') keep theirs.
  void prepareCallbackPriority();
  /// Runtime reconfiguration (ros/reconfigure.h, which has validated next): takes next's runtime fields into the
  /// config, the running estimator and the outputs, in one call.
  /// Empty on success, else why it was not applied (the estimator untouched).
  std::string applyParams(const EstimatorNodeConfig& next);
  const EstimatorNodeConfig& config() const { return cfg_; }

 private:
  void onImu(const sensor_msgs::ImuConstPtr& m);
  void onToa(const toa_imu_localization::ToaRangeArrayConstPtr& m);
  void onHeight(const sensor_msgs::RangeConstPtr& m);
  template <class F>
  void guarded(const char* where, F&& f);
  void publishStatus(const StreamUpdate& u);
  void stop(const std::string& why);
  // Operation services (their own callback queue and thread, so that waiting for the worker never holds up the
  // IMU callback): ~reset, ~set_pose, ~get_state, and /initialpose (RViz "2D Pose Estimate").
  bool onReset(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res);
  bool onSetPose(toa_imu_localization::SetPose::Request& req, toa_imu_localization::SetPose::Response& res);
  bool onGetState(toa_imu_localization::GetState::Request&, toa_imu_localization::GetState::Response& res);
  void onInitialPose(const geometry_msgs::PoseWithCovarianceStampedConstPtr& m);
  /// Runs op on the worker and waits for it; "" or the failure.
  std::string operate(const std::function<void(pipeline::InputSequencer&)>& op);
  void checkHealth();
  pipeline::RunRecord record() const;

  EstimatorNodeConfig cfg_;
  std::string name_;
  std::unique_ptr<EstimatorOutputs> out_;
  std::unique_ptr<pipeline::AsyncSequencer> seq_;  // after out_: destroyed (worker joined) before it
  std::unique_ptr<GroundTruthInput> gt_in_;
  ros::Subscriber imu_sub_, toa_sub_, height_sub_;
  ros::Publisher status_pub_;
  tf2_ros::TransformBroadcaster tf_;
  ros::WallTimer health_timer_;
  std::unique_ptr<TopicWatch> imu_watch_, toa_watch_, gt_watch_, height_watch_;
  // Under stats_mu_ (written by the callbacks, read by the worker's status and by finish()).
  mutable std::mutex stats_mu_;
  RejectCounter node_rejects_;
  SeqCounter imu_seq_, toa_seq_, height_seq_;
  double imu_cb_max_ms_ = 0.0, imu_cb_total_ms_ = 0.0;
  // Under odom_mu_ (written by the IMU callback): the odometry published and its latencies.
  mutable std::mutex odom_mu_;
  Trajectory odom_traj_;
  std::vector<double> odom_latency_ms_;
  double odom_latency_max_ms_ = 0.0;
  // The callbacks' real-time priority (node_config.h callback_realtime_priority): permitted (0: not), in force
  // now, and the IMU callbacks run with it (of imu_seq_.messages).
  int callback_priority_ = 0;
  bool callback_rt_on_ = false;
  size_t imu_callbacks_rt_ = 0;
  void pacePriority();  // IMU callback: the priority for the input path's pace (AsyncSequencer::imuAtRealTime)
  double last_path_t_ = -1e300;  // worker: estimator time of the last path publication
  std::atomic<size_t> callback_errors_{0};
  std::atomic<bool> finished_{false}, stopping_{false};
  std::mutex finish_mu_;
  int exit_code_ = 0;
  ros::WallTime last_imu_wall_;  // spinner thread only (IMU callback, health timer)
  ros::CallbackQueue op_queue_;
  std::unique_ptr<ros::AsyncSpinner> op_spinner_;
  ros::ServiceServer reset_srv_, set_pose_srv_, get_state_srv_;
  ros::Subscriber initialpose_sub_;
  friend class GraphOutputs;
  friend class FilterOutputs;
  friend std::unique_ptr<EstimatorOutputs> makeOutputs(EstimatorNode& node, ros::NodeHandle& nh);
};

/// main() of the three estimator nodes: runs the node until shutdown, then writes its outputs; returns the exit
/// code (1: bad parameters or a failure during the run).
int runEstimatorNode(int argc, char** argv, const char* node_name, const std::string& estimator);

}  // namespace ros_layer
}  // namespace til
