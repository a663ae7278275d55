// pf_node: /imu0 + /toa -> the pf estimator -> odometry, tf, status (docs/ros.md). All logic lives in
// ros_layer::EstimatorNode and the estimation core.
#include "toa_imu_localization/ros/estimator_node.h"

int main(int argc, char** argv) { return til::ros_layer::runEstimatorNode(argc, argv, "pf_node", "pf"); }
