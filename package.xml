<?xml version="1.0"?>
<package format="3">
  <name>toa_imu_localization</name>
  <version>0.1.0</version>
  <description>
    Indoor drone localisation from simulated 5G NR time-of-arrival ranges and an IMU: a 5G PRS signal layer that
    turns ground truth into ranges, an incremental factor-graph smoother (IMU preintegration, range factors) on
    Eigen and CHOLMOD, ROS 1 nodes, evaluation against the reference paper, and baselines.
  </description>
  <maintainer email="maintainers@toa-imu-localization.invalid">toa_imu_localization maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>message_generation</build_depend>
  <exec_depend>message_runtime</exec_depend>

  <depend>roscpp</depend>
  <depend>rosbag</depend>
  <depend>std_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>tf2</depend>
  <depend>tf2_ros</depend>
  <depend>std_srvs</depend>
  <depend>eigen</depend>
  <depend>suitesparse</depend>
  <depend>mrpt2</depend>
  <depend>yaml-cpp</depend>

  <test_depend>gtest</test_depend>
  <test_depend>rostest</test_depend>
</package>
