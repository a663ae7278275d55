<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>toa_imu_localization</name>
  <version>0.1.0</version>
  <description>
    Indoor drone localisation from simulated 5G NR time-of-arrival ranges and an IMU: a 5G PRS signal layer that
    turns ground truth into ranges, an incremental factor-graph smoother (IMU preintegration, range factors) on
    Eigen and CHOLMOD, ROS 1 nodes and nodelets, evaluation against the reference paper, and baselines.
  </description>
  <maintainer email="maintainers@toa-imu-localization.invalid">toa_imu_localization maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>

  <!-- ROS: messages, nodes, nodelets, runtime reconfiguration -->
  <build_depend>message_generation</build_depend>
  <exec_depend>message_runtime</exec_depend>
  <depend>roscpp</depend>
  <depend>rosbag</depend>
  <depend>roslib</depend>
  <depend>std_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>tf2</depend>
  <depend>tf2_ros</depend>
  <depend>std_srvs</depend>
  <depend>nodelet</depend>
  <depend>pluginlib</depend>
  <depend>dynamic_reconfigure</depend>
  <!-- the launch files: roslaunch, rosbag play, RViz (unless headless:=true) -->
  <exec_depend>roslaunch</exec_depend>
  <exec_depend>rviz</exec_depend>

  <!-- system libraries (rosdep keys of rosdistro's base.yaml) -->
  <depend>eigen</depend>
  <depend>suitesparse</depend>
  <depend>libfftw3</depend>
  <depend>mrpt</depend>
  <depend>yaml-cpp</depend>
  <depend>nlohmann-json-dev</depend>

  <!-- tests (ctest, scripts/test): gtest, rostest, the catkin_lint check, plots, the RViz screenshot under Xvfb -->
  <test_depend>gtest</test_depend>
  <test_depend>rostest</test_depend>
  <test_depend>python3-catkin-lint</test_depend>
  <test_depend>python3-matplotlib</test_depend>
  <test_depend>python3-numpy</test_depend>
  <test_depend>python3-yaml</test_depend>
  <test_depend>xvfb</test_depend>
  <test_depend>imagemagick</test_depend>

  <export>
    <nodelet plugin="${prefix}/nodelet_plugins.xml"/>
  </export>
</package>
