/// @file conversions.h
/// @brief Message <-> core struct conversions (no logic beyond unit-free copying and frame bookkeeping).
#pragma once

#include <geometry_msgs/PoseStamped.h>
#include <geometry_msgs/TransformStamped.h>
#include <nav_msgs/Odometry.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/Range.h>

#include <optional>
#include <string>
#include <vector>

#include "toa_imu_localization/ToaRangeArray.h"
#include "toa_imu_localization/common/types.h"
#include "toa_imu_localization/radio/toa_generator.h"
#include "toa_imu_localization/estimation/estimator.h"

namespace til {
namespace ros_layer {

ros::Time stampOf(double t_s);
double msSince(const ros::WallTime& t);

/// Header sequence bookkeeping: messages received and the gaps (dropped messages upstream or in the queue).
struct SeqCounter {
  size_t messages = 0, gaps = 0;
  uint32_t last = 0;
  bool have = false;
  void add(uint32_t seq) {
    ++messages;
    if (have && seq > last + 1) gaps += seq - last - 1;
    last = seq;
    have = true;
  }
};

/// Stamp -> seconds exactly as the dataset readers convert ns (nsToSeconds), so that a bag and its CSV folder give
/// bit-identical times (the TOA noise streams are seeded from the bits of the epoch time).
double toSeconds(const ros::Time& t);
ImuSample fromMsg(const sensor_msgs::Imu& m);
sensor_msgs::Imu toImuMsg(const ImuSample& s, const std::string& frame_id);
StampedPose fromMsg(const geometry_msgs::TransformStamped& m);
StampedPose fromMsg(const geometry_msgs::PoseStamped& m);
StampedPose fromMsg(const nav_msgs::Odometry& m);
geometry_msgs::TransformStamped toTransformMsg(const StampedPose& p, const std::string& frame, const std::string& child);
geometry_msgs::Pose toPoseMsg(const Pose3& p);
/// A downward range (e.g. a time-of-flight sensor under the vehicle) with the given sigma, or the reason it is not
/// one: a range outside the message's [min_range, max_range] (REP 117: +-Inf and readings out of range are no
/// measurement of the floor) or not a number.
std::optional<HeightMeasurement> heightFromMsg(const sensor_msgs::Range& m, double sigma_m, std::string* why);
/// A downward range as sensor_msgs/Range (INFRARED, the given limits and field of view).
sensor_msgs::Range toRangeMsg(const HeightMeasurement& h, const std::string& frame_id, double min_range_m,
                              double max_range_m, double field_of_view_rad);

/// One ToaRange per measurement; truth fields (true range, error) only if with_truth, NaN otherwise.
toa_imu_localization::ToaRange toMsg(const RangeMeasurement& r, const Vec3& bs_position, bool with_truth);
/// The same with the report fields of the radio layer (SNR, RSRP, first/strongest; with_truth: LOS state, true
/// first-path excess delay, clock offsets).
toa_imu_localization::ToaRange toMsg(const radio::ToaDiagnostics& d, const Vec3& bs_position, bool with_truth);
/// Ranges of an array, all stamped with the array's header.stamp.
std::vector<RangeMeasurement> fromMsg(const toa_imu_localization::ToaRangeArray& m);

/// Pose covariance in the estimator's tangent [dtheta_body, dp_world] (6x6) -> ROS's row-major 6x6 in
/// [x y z rot_x rot_y rot_z] about the fixed map axes.
void toRosPoseCovariance(const MatX& cov_tangent, const Mat3& R_world_body, boost::array<double, 36>* out);
/// The 3x3 position block of the tangent covariance (world frame).
Mat3 positionCovariance(const MatX& cov_tangent);

}  // namespace ros_layer
}  // namespace til
