// pf_node: /imu0 + /toa -> the pf baseline -> odometry, tf, status, particles. All logic lives in BaselineRos
// and the baseline filter.
#include <ros/ros.h>

#include "toa_imu_localization/ros/baseline_ros.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "pf_node");
  ros::NodeHandle nh, pnh("~");
  try {
    til::ros_layer::BaselineRos node(nh, pnh, "pf");
    ros::spin();
    node.finish();  // after Ctrl-C / roslaunch shutdown: the trajectory and metrics files
  } catch (const std::exception& e) {
    ROS_FATAL("pf_node cannot start: %s", e.what());
    return 1;
  }
  return 0;
}
