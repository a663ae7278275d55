// estimator_node: /imu0 + /toa -> odometry, smoothed path, tf, markers, status. All logic lives in EstimatorRos
// and the estimation core.
#include <ros/ros.h>

#include "toa_imu_localization/ros/estimator_ros.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "estimator_node");
  ros::NodeHandle nh, pnh("~");
  try {
    til::ros_layer::EstimatorRos node(nh, pnh);
    ros::spin();
    node.finish();  // after Ctrl-C / roslaunch shutdown: final refinement and the trajectory files
  } catch (const std::exception& e) {
    ROS_FATAL("estimator_node cannot start: %s", e.what());
    return 1;
  }
  return 0;
}
