/// @file ground_truth_input.h
/// @brief Ground-truth subscription shared by both nodes: the official EuRoC bag's Vicon marker pose
///        (geometry_msgs/TransformStamped on /vicon/firefly_sbx/firefly_sbx) with the vicon0 marker-to-body
///        extrinsic applied, or a body pose as PoseStamped / Odometry. Delivers body poses in the map frame.
#pragma once

#include <ros/ros.h>

#include <functional>
#include <string>
#include <vector>

#include "toa_imu_localization/common/types.h"
#include "toa_imu_localization/ros/param_reader.h"

namespace til {
namespace ros_layer {

/// T_BS of EuRoC's vicon0/sensor.yaml (row-major 4x4; p_body = T_BS p_marker).
std::vector<double> eurocViconTBS();

struct GroundTruthInputConfig {
  std::string topic = "/vicon/firefly_sbx/firefly_sbx";
  std::string type = "transform";   ///< transform | pose | odometry
  bool is_marker = true;            ///< apply T_BS: the message is the Vicon marker pose, not the body pose
  std::vector<double> T_BS = eurocViconTBS();
  /// Reads ground_truth_topic, ground_truth_type, ground_truth_is_marker, vicon_T_BS.
  void read(ParamReader& r);
};

class GroundTruthInput {
 public:
  using Callback = std::function<void(const StampedPose& body_in_map)>;
  /// Throws std::invalid_argument if the configuration is bad (read() has already listed problems).
  GroundTruthInput(ros::NodeHandle& nh, const GroundTruthInputConfig& cfg, Callback cb);
  const std::string& topic() const { return cfg_.topic; }

 private:
  void deliver(const StampedPose& p);
  GroundTruthInputConfig cfg_;
  Pose3 T_BS_;
  Callback cb_;
  ros::Subscriber sub_;
};

/// Tracks when a topic last delivered a message; warns (rate-limited) when it is silent and once when it recovers.
class TopicWatch {
 public:
  TopicWatch(std::string topic, double warn_after_s) : topic_(std::move(topic)), warn_after_s_(warn_after_s) {}
  void received();
  /// Call periodically (wall clock); logs at most once per warn_after_s while silent.
  void check();
  size_t count() const { return count_; }
  const std::string& topic() const { return topic_; }

 private:
  std::string topic_;
  double warn_after_s_;
  ros::WallTime start_ = ros::WallTime::now(), last_, last_warn_;
  size_t count_ = 0;
  bool silent_ = false;
};

}  // namespace ros_layer
}  // namespace til
