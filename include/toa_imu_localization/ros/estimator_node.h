/// @file estimator_node.h
/// @brief estimator_node, pf_node and eskf_node: /imu0 + /toa (+ ground truth for initialisation and metrics) ->
///        pipeline::InputSequencer -> a StreamEstimator (the graph, the particle filter or the ESKF, the classes the
///        offline runner drives) -> odometry, tf, per-update status, and at shutdown the trajectories and
///        metrics.json. The callbacks only convert messages and feed the sequencer; what differs between the
///        estimators plugs in as an EstimatorOutputs (graph: odometry at IMU rate, smoothed path, markers; filters:
///        odometry per epoch, and the particle cloud for the PF).
///
/// Failures: an exception from the estimator is counted (run.errors in metrics.json, "errors" in the status) and
/// the estimator restarts from its last good state; past max_recoveries, or on any other exception in a callback,
/// the node writes its outputs and shuts down. finish() always writes the outputs; its return value is the exit
/// code (0 only when no failure happened).
#pragma once

#include <ros/ros.h>
#include <sensor_msgs/Imu.h>
#include <tf2_ros/transform_broadcaster.h>

#include <memory>
#include <string>

#include "toa_imu_localization/ToaRangeArray.h"
#include "toa_imu_localization/pipeline/input_sequencer.h"
#include "toa_imu_localization/pipeline/run_report.h"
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
  /// After each estimator update (e: the epoch it processed).
  virtual void update(const StreamUpdate& u, const Epoch& e) = 0;
  /// After each IMU sample the estimator has received.
  virtual void imu(const ImuSample&) {}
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
  /// Runtime reconfiguration (ros/reconfigure.h, which has validated next): takes next's runtime fields into the
  /// config, the running estimator and the outputs, in one call.
  void applyParams(const EstimatorNodeConfig& next);
  const EstimatorNodeConfig& config() const { return cfg_; }

 private:
  void onImu(const sensor_msgs::ImuConstPtr& m);
  void onToa(const toa_imu_localization::ToaRangeArrayConstPtr& m);
  template <class F>
  void guarded(const char* where, F&& f);
  void publishStatus(const StreamUpdate& u);
  void checkHealth();
  pipeline::RunRecord record() const;

  EstimatorNodeConfig cfg_;
  std::string name_;
  std::unique_ptr<pipeline::InputSequencer> seq_;
  std::unique_ptr<EstimatorOutputs> out_;
  std::unique_ptr<GroundTruthInput> gt_in_;
  ros::Subscriber imu_sub_, toa_sub_;
  ros::Publisher status_pub_;
  tf2_ros::TransformBroadcaster tf_;
  ros::WallTimer health_timer_;
  std::unique_ptr<TopicWatch> imu_watch_, toa_watch_, gt_watch_;
  RejectCounter node_rejects_;
  SeqCounter imu_seq_, toa_seq_;
  double imu_cb_max_ms_ = 0.0, imu_cb_total_ms_ = 0.0;
  size_t callback_errors_ = 0;
  bool finished_ = false, stopping_ = false;
  int exit_code_ = 0;
  ros::WallTime last_imu_wall_;
  friend class GraphOutputs;
  friend class FilterOutputs;
  friend std::unique_ptr<EstimatorOutputs> makeOutputs(EstimatorNode& node, ros::NodeHandle& nh);
};

/// main() of the three estimator nodes: runs the node until shutdown, then writes its outputs; returns the exit
/// code (1: bad parameters or a failure during the run).
int runEstimatorNode(int argc, char** argv, const char* node_name, const std::string& estimator);

}  // namespace ros_layer
}  // namespace til
