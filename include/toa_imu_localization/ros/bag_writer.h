/// @file bag_writer.h
/// @brief EuRoC ASL folder (official mav0/ or the flat layout) -> rosbag with the official EuRoC bag's topics and
///        types: /imu0 (sensor_msgs/Imu, frame imu4) and /vicon/firefly_sbx/firefly_sbx
///        (geometry_msgs/TransformStamped, frame world, child vicon/firefly_sbx/firefly_sbx) carrying the Vicon
///        MARKER pose T_world_marker = T_world_body * T_BS (the ground truth CSV is the body pose).
#pragma once

#include <string>
#include <vector>

#include "toa_imu_localization/common/dataset_io.h"

namespace til {
namespace ros_layer {

struct BagWriteOptions {
  std::vector<double> T_BS;            ///< vicon0 sensor.yaml T_BS, row-major 4x4 (eurocViconTBS() by default)
  double duration_s = 0.0;             ///< only up to duration_s after the first ground-truth pose (0: all)
  std::string imu_topic = "/imu0";
  std::string gt_topic = "/vicon/firefly_sbx/firefly_sbx";
};

struct BagWriteStats {
  size_t imu = 0, groundtruth = 0;
  double t_begin = 0, t_end = 0;
};

/// Writes the bag (throws std::runtime_error naming the problem: unreadable data, unwritable path, bad T_BS).
BagWriteStats writeEurocBag(const Dataset& data, const std::string& out_bag, const BagWriteOptions& opt);

}  // namespace ros_layer
}  // namespace til
