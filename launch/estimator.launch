<!-- The estimator node alone: /imu0 + /toa -> odometry, path, tf, markers, status. -->
<launch>
  <arg name="bs_file" default="$(find toa_imu_localization)/config/base_stations.yaml"/>  <!-- deployment file (every key documented in it) -->
  <arg name="num_bs" default="0"/>  <!-- the first K stations of bs_file; 0: all -->
  <arg name="output_dir" default=""/>
  <arg name="exit_when_idle_s" default="0.0"/>
  <arg name="output" default="screen"/>
  <arg name="required" default="false"/>
  <node pkg="toa_imu_localization" type="estimator_node" name="estimator_node" output="$(arg output)"
        required="$(arg required)">
    <rosparam command="load" file="$(find toa_imu_localization)/config/estimator.yaml"/>
    <param name="bs_file" value="$(arg bs_file)"/>
    <param name="num_bs" value="$(arg num_bs)"/>
    <param name="output_dir" value="$(arg output_dir)"/>
    <param name="exit_when_idle_s" value="$(arg exit_when_idle_s)"/>
  </node>
</launch>
