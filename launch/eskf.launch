<!-- The eskf baseline node alone: /imu0 + /toa -> eskf/odometry, eskf/status, tf map -> base_link_eskf. -->
<launch>
  <arg name="num_bs" default="5"/>
  <arg name="output_dir" default=""/>
  <arg name="exit_when_idle_s" default="0.0"/>
  <arg name="output" default="screen"/>
  <arg name="required" default="false"/>
  <node pkg="toa_imu_localization" type="eskf_node" name="eskf_node" output="$(arg output)"
        required="$(arg required)">
    <rosparam command="load" file="$(find toa_imu_localization)/config/eskf.yaml"/>
    <param name="base_stations_file" value="$(find toa_imu_localization)/config/base_stations.yaml"/>
    <param name="num_bs" value="$(arg num_bs)"/>
    <param name="output_dir" value="$(arg output_dir)"/>
    <param name="exit_when_idle_s" value="$(arg exit_when_idle_s)"/>
  </node>
</launch>
