/// @file estimator_ros.h
/// @brief The estimator node: /imu0 + /toa (+ ground truth for initialisation and metrics) -> pipeline::Estimator
///        -> odometry at IMU rate, smoothed path, tf map -> base_link, markers, per-update status.
///
/// Ordering: the node grid starts at the first TOA stamp (so TOA epochs fall on nodes). Each IMU sample is held
/// until the TOA epoch at or before it has arrived, or at most toa_wait_s of IMU time, so that the estimator sees
/// the same input order as the offline runner whenever the generator keeps up.
#pragma once

#include <diagnostic_msgs/DiagnosticArray.h>
#include <nav_msgs/Path.h>
#include <ros/ros.h>
#include <sensor_msgs/Imu.h>
#include <tf2_ros/transform_broadcaster.h>

#include <deque>
#include <map>
#include <memory>

#include "toa_imu_localization/ToaRangeArray.h"
#include "toa_imu_localization/pipeline/estimator.h"
#include "toa_imu_localization/pipeline/ground_truth_buffer.h"
#include "toa_imu_localization/pipeline/run_report.h"
#include "toa_imu_localization/ros/ground_truth_input.h"
#include "toa_imu_localization/ros/node_config.h"

namespace til {
namespace ros_layer {

class EstimatorRos {
 public:
  /// Throws std::invalid_argument with every parameter problem listed.
  EstimatorRos(ros::NodeHandle& nh, ros::NodeHandle& pnh);
  /// Final refinement, outputs (output_dir) and a summary on stdout. Idempotent.
  void finish();
  bool finished() const { return finished_; }

 private:
  void onImu(const sensor_msgs::ImuConstPtr& m);
  void onToa(const toa_imu_localization::ToaRangeArrayConstPtr& m);
  void onGroundTruth(const StampedPose& p);
  void reset(const std::string& why);
  void tryInitialize();
  void release(bool flush);
  void process(const ImuSample& s);
  void publishOdometry(const ImuSample& s);
  void publishMarkers(const ros::Time& stamp);
  void publishStatus(const pipeline::NodeUpdate& u);
  void publishPath();
  void checkHealth();
  void warnOnce(const std::string& reason, const std::string& what);
  pipeline::RunRecord record();

  EstimatorNodeConfig cfg_;
  std::unique_ptr<pipeline::Estimator> est_;
  std::unique_ptr<GroundTruthInput> gt_in_;
  pipeline::GroundTruthBuffer gt_;
  Trajectory gt_all_;
  ros::Subscriber imu_sub_, toa_sub_;
  ros::Publisher odom_pub_, path_pub_, gt_path_pub_, marker_pub_, status_pub_;
  tf2_ros::TransformBroadcaster tf_;
  ros::Timer path_timer_;
  ros::WallTimer health_timer_;
  std::unique_ptr<TopicWatch> imu_watch_, toa_watch_, gt_watch_;
  RejectCounter node_rejects_;

  std::deque<ImuSample> imu_hold_;      ///< received, not yet given to the estimator
  std::vector<ImuSample> static_window_;
  std::deque<RangeMeasurement> toa_before_init_;
  double first_toa_t_ = -1.0, last_toa_t_ = -1e300, last_imu_t_ = -1e300;
  MatX newest_cov_;
  std::vector<RangeMeasurement> latest_ranges_;
  Trajectory online_;
  std::vector<double> update_ms_;
  double imu_cb_max_ms_ = 0.0, imu_cb_total_ms_ = 0.0;
  size_t imu_msgs_ = 0, toa_msgs_ = 0, imu_seq_gaps_ = 0, toa_seq_gaps_ = 0, resets_ = 0;
  uint32_t last_imu_seq_ = 0, last_toa_seq_ = 0;
  bool have_imu_seq_ = false, have_toa_seq_ = false, finished_ = false;
  ros::WallTime last_imu_wall_;
};

}  // namespace ros_layer
}  // namespace til
