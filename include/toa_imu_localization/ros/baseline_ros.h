/// @file baseline_ros.h
/// @brief pf_node and eskf_node: /imu0 + /toa (+ ground truth for initialisation and metrics) -> a baseline filter
///        (baseline::ParticleFilter or baseline::Eskf, the same classes the offline runner drives) -> odometry at the
///        filter's epoch rate (10 Hz by default; the filters update and output per epoch, not per IMU sample), tf
///        map -> base_link_<name>, a status per epoch and, for the PF, a PoseArray of (a subsample of) the particles.
///        Initialisation and IMU holding are the estimator node's (ros/node_common.h); outputs at shutdown as
///        estimator_node (TUM trajectory, metrics.json), the filter's estimates being both "smoothed" and "online".
#pragma once

#include <ros/ros.h>
#include <sensor_msgs/Imu.h>
#include <tf2_ros/transform_broadcaster.h>

#include <deque>
#include <memory>

#include "toa_imu_localization/ToaRangeArray.h"
#include "toa_imu_localization/pipeline/ground_truth_buffer.h"
#include "toa_imu_localization/pipeline/run_report.h"
#include "toa_imu_localization/pipeline/stream_estimator.h"
#include "toa_imu_localization/ros/ground_truth_input.h"
#include "toa_imu_localization/ros/node_common.h"
#include "toa_imu_localization/ros/node_config.h"

namespace til {
namespace ros_layer {

class BaselineRos {
 public:
  /// estimator: pf | eskf. Throws std::invalid_argument with every parameter problem listed.
  BaselineRos(ros::NodeHandle& nh, ros::NodeHandle& pnh, const std::string& estimator);
  /// Outputs (output_dir) and a summary on stdout. Idempotent.
  void finish();
  const std::string& nodeName() const { return node_name_; }

 private:
  std::unique_ptr<pipeline::StreamEstimator> makeFilter() const;
  void onImu(const sensor_msgs::ImuConstPtr& m);
  void onToa(const toa_imu_localization::ToaRangeArrayConstPtr& m);
  void onGroundTruth(const StampedPose& p);
  void reset(const std::string& why);
  void tryInitialize();
  void release(bool flush);
  void process(const ImuSample& s);
  void publish(const pipeline::StreamUpdate& u, const ImuSample& s);
  void checkHealth();
  void warnOnce(const std::string& reason, const std::string& what);
  pipeline::RunRecord record() const;

  BaselineNodeConfig cfg_;
  std::string node_name_;
  std::unique_ptr<pipeline::StreamEstimator> est_;
  std::unique_ptr<GroundTruthInput> gt_in_;
  pipeline::GroundTruthBuffer gt_;
  Trajectory gt_all_;
  ros::Subscriber imu_sub_, toa_sub_;
  ros::Publisher odom_pub_, particles_pub_, status_pub_;
  tf2_ros::TransformBroadcaster tf_;
  ros::WallTimer health_timer_;
  std::unique_ptr<TopicWatch> imu_watch_, toa_watch_, gt_watch_;
  RejectCounter node_rejects_;

  std::deque<ImuSample> imu_hold_;
  std::vector<ImuSample> static_window_;
  std::deque<RangeMeasurement> toa_before_init_;
  double first_toa_t_ = -1.0, last_toa_t_ = -1e300, last_imu_t_ = -1e300;
  Trajectory online_;
  std::vector<double> update_ms_;
  SeqCounter imu_seq_, toa_seq_;
  double imu_cb_max_ms_ = 0.0;
  size_t resets_ = 0, updates_published_ = 0;
  bool finished_ = false;
  ros::WallTime last_imu_wall_;
};

}  // namespace ros_layer
}  // namespace til
