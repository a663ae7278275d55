/// @file toa_generator_ros.h
/// @brief The TOA generator node: ground truth (Vicon marker or body pose) -> 5G NR TOA ranges on a 5 Hz epoch
///        grid t_first + k / rate_hz, computed by radio::ToaGenerator exactly as the offline pipeline does.
#pragma once

#include <ros/ros.h>

#include <memory>

#include "toa_imu_localization/common/reject_counter.h"
#include "toa_imu_localization/sim/faults.h"
#include "toa_imu_localization/input/ground_truth_buffer.h"
#include "toa_imu_localization/radio/toa_generator.h"
#include "toa_imu_localization/ros/ground_truth_input.h"
#include "toa_imu_localization/ros/node_config.h"

namespace til {
namespace ros_layer {

class ToaGeneratorRos {
 public:
  /// Throws std::invalid_argument with every parameter problem listed.
  ToaGeneratorRos(ros::NodeHandle& nh, ros::NodeHandle& pnh);
  size_t epochsPublished() const { return epochs_; }

 private:
  void onGroundTruth(const StampedPose& body);
  void restartGrid(const std::string& why);
  void warn(const std::string& reason, const std::string& what);

  ToaGeneratorNodeConfig cfg_;
  std::unique_ptr<radio::ToaGenerator> gen_;
  std::unique_ptr<GroundTruthInput> gt_in_;
  pipeline::GroundTruthBuffer gt_;
  ros::Publisher toa_pub_, truth_pub_;
  ros::WallTimer watch_timer_;
  std::unique_ptr<TopicWatch> watch_;
  RejectCounter rejected_;
  std::unique_ptr<pipeline::RangeFaults> faults_;  ///< the faults parameter; restarted with the grid
  pipeline::FaultCounts fault_counts_;
  bool have_first_ = false;
  double t_first_ = 0.0;
  long next_k_ = 0;
  size_t epochs_ = 0;
  uint32_t seq_ = 0;
};

}  // namespace ros_layer
}  // namespace til
