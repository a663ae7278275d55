// toa_generator_node: ground truth -> 5G NR TOA ranges (/toa, /toa_truth). All logic lives in ToaGeneratorRos
// and the radio core.
#include <ros/ros.h>

#include "toa_imu_localization/ros/toa_generator_ros.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "toa_generator_node");
  ros::NodeHandle nh, pnh("~");
  try {
    til::ros_layer::ToaGeneratorRos node(nh, pnh);
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("toa_generator_node cannot start: %s", e.what());
    return 1;
  }
  return 0;
}
