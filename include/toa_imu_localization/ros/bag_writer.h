/// @file bag_writer.h
/// @brief EuRoC ASL folder (official mav0/ or the flat layout) -> rosbag with the official EuRoC bag's topics and
///        types: /imu0 (sensor_msgs/Imu, frame imu4) and /vicon/firefly_sbx/firefly_sbx
///        (geometry_msgs/TransformStamped, frame world, child vicon/firefly_sbx/firefly_sbx) carrying the Vicon
///        MARKER pose T_world_marker = T_world_body * T_BS (the ground truth CSV is the body pose).
#pragma once

#include <map>
#include <string>
#include <vector>

#include "toa_imu_localization/io/dataset_io.h"

namespace til {
namespace ros_layer {

struct BagWriteOptions {
  std::vector<double> T_BS;            ///< vicon0 sensor.yaml T_BS, row-major 4x4 (eurocViconTBS() by default)
  double duration_s = 0.0;             ///< only up to duration_s after the first ground-truth pose (0: all)
  std::string imu_topic = "/imu0";
  std::string gt_topic = "/vicon/firefly_sbx/firefly_sbx";
  /// Recorded ranges (e.g. a UTIL UWB flight's two-way ranges), written on toa_topic as one
  /// toa_imu_localization/ToaRangeArray per distinct stamp, interleaved by time; empty: no range messages.
  /// Only kToa ranges can be carried (the message has no measurement type): any other type is an error.
  std::vector<RangeMeasurement> ranges;
  std::map<int, Vec3> bs_positions;  ///< the stations of the ranges (the messages' bs_position); every id needed
  std::string toa_topic = "/toa";
  /// Added to every stamp written (for data whose clock starts at 0: a bag cannot hold stamps <= 0) [s].
  double time_offset_s = 0.0;
  std::string toa_frame = "map";     ///< header.frame_id of the range arrays (the estimator node's map_frame)
  /// Downward ranges (e.g. a UTIL flight's tof.csv), written on height_topic as sensor_msgs/Range (the estimator
  /// node's height_topic), each before the IMU sample stamped after it, as the offline runs feed them; empty: none.
  std::vector<HeightMeasurement> heights;
  std::string height_topic = "/tof";
  std::string height_frame = "tof";
  double height_min_range_m = 0.0, height_max_range_m = 4.0;  ///< the messages' limits [m]
  double height_field_of_view_rad = 0.47;                     ///< the messages' field of view [rad]
  /// A flight without ground truth (a real flight as recorded, with ranges) is written without the ground-truth
  /// topic; false: no ground truth is an error.
  bool ranges_only_ok = false;
};

struct BagWriteStats {
  size_t imu = 0, groundtruth = 0, range_arrays = 0, heights = 0;
  double t_begin = 0, t_end = 0;
};

/// Writes the bag (throws std::runtime_error naming the problem: unreadable data, unwritable path, bad T_BS).
BagWriteStats writeEurocBag(const Dataset& data, const std::string& out_bag, const BagWriteOptions& opt);

}  // namespace ros_layer
}  // namespace til
