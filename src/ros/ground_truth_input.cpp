#include "toa_imu_localization/ros/ground_truth_input.h"

#include <geometry_msgs/PoseStamped.h>
#include <geometry_msgs/TransformStamped.h>
#include <nav_msgs/Odometry.h>

#include <stdexcept>

#include "toa_imu_localization/input/ground_truth_buffer.h"
#include "toa_imu_localization/ros/conversions.h"

namespace til {
namespace ros_layer {

std::vector<double> eurocViconTBS() { return pipeline::eurocViconTBS(); }

void GroundTruthInputConfig::read(ParamReader& r) {
  r.get("ground_truth_topic", &topic);
  r.get("ground_truth_type", &type);
  r.get("ground_truth_is_marker", &is_marker);
  r.getFixed("vicon_T_BS", &T_BS, 16);
  if (type != "transform" && type != "pose" && type != "odometry")
    r.problem("ground_truth_type: '" + type + "' is not one of transform, pose, odometry");
  if (!pipeline::poseFromRowMajor4x4(T_BS)) r.problem("vicon_T_BS: not a rigid 4x4 transform (row-major, last row 0 0 0 1)");
  if (topic.empty()) r.problem("ground_truth_topic: must not be empty");
}

GroundTruthInput::GroundTruthInput(ros::NodeHandle& nh, const GroundTruthInputConfig& cfg, Callback cb)
    : cfg_(cfg), cb_(std::move(cb)) {
  const auto T = pipeline::poseFromRowMajor4x4(cfg_.T_BS);
  if (!T) throw std::invalid_argument("vicon_T_BS is not a rigid transform");
  T_BS_ = *T;
  // 1000 s of a 100 Hz Vicon stream (a 1000 s bag played faster than the consumer computes): a consumer that
  // stalls loses nothing. A queue holds only what is waiting: memory is spent only when it fills.
  const uint32_t q = 100000;
  if (cfg_.type == "transform")
    sub_ = nh.subscribe<geometry_msgs::TransformStamped>(cfg_.topic, q, [this](const geometry_msgs::TransformStampedConstPtr& m) { deliver(fromMsg(*m)); });
  else if (cfg_.type == "pose")
    sub_ = nh.subscribe<geometry_msgs::PoseStamped>(cfg_.topic, q, [this](const geometry_msgs::PoseStampedConstPtr& m) { deliver(fromMsg(*m)); });
  else if (cfg_.type == "odometry")
    sub_ = nh.subscribe<nav_msgs::Odometry>(cfg_.topic, q, [this](const nav_msgs::OdometryConstPtr& m) { deliver(fromMsg(*m)); });
  else
    throw std::invalid_argument("unknown ground_truth_type " + cfg_.type);
}

void GroundTruthInput::deliver(const StampedPose& p) {
  if (!cfg_.is_marker || p.q_world_body.norm() < 1e-6) return cb_(p);  // a zero quaternion is rejected downstream
  StampedPose m = p;
  m.q_world_body.normalize();  // pipeline::viaViconMarker repeats these steps for the offline runner
  cb_(pipeline::bodyFromMarker(m, T_BS_));
}

void TopicWatch::received() {
  ++count_;
  last_ = ros::WallTime::now();
  if (silent_) {
    ROS_INFO("%s: receiving again after %.1f s of silence", topic_.c_str(), (last_ - last_warn_).toSec());
    silent_ = false;
  }
}

void TopicWatch::check() {
  const ros::WallTime now = ros::WallTime::now();
  const ros::WallTime ref = count_ ? last_ : start_;
  if ((now - ref).toSec() < warn_after_s_) return;
  if (silent_ && (now - last_warn_).toSec() < 10.0 * warn_after_s_) return;
  if (count_ == 0)
    ROS_WARN("no message on %s for %.1f s since start (still waiting)", topic_.c_str(), (now - ref).toSec());
  else
    ROS_WARN("no message on %s for %.1f s (%zu received so far; still waiting)", topic_.c_str(), (now - ref).toSec(), count_);
  silent_ = true;
  last_warn_ = now;
}

}  // namespace ros_layer
}  // namespace til
