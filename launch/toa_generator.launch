<!-- The TOA generator node alone: ground truth -> /toa, /toa_truth. -->
<launch>
  <arg name="scenario" default="mmmagic_indoor_los"/>
  <arg name="bs_file" default="$(find toa_imu_localization)/config/base_stations.yaml"/>  <!-- deployment file (every key documented in it) -->
  <arg name="num_bs" default="0"/>  <!-- the first K stations of bs_file; 0: all -->
  <arg name="mode" default="paper"/>
  <arg name="seed" default="1"/>
  <arg name="faults" default=""/>  <!-- fault spec on the published ranges (docs/faults.md); "": none -->
  <arg name="output" default="screen"/>
  <node pkg="toa_imu_localization" type="toa_generator_node" name="toa_generator_node" output="$(arg output)">
    <rosparam command="load" file="$(find toa_imu_localization)/config/toa_generator.yaml"/>
    <param name="scenario_dir" value="$(find toa_imu_localization)/config/scenarios"/>
    <param name="bs_file" value="$(arg bs_file)"/>
    <param name="scenario" value="$(arg scenario)"/>
    <param name="num_bs" value="$(arg num_bs)"/>
    <param name="mode" value="$(arg mode)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="faults" type="str" value="$(arg faults)"/>
  </node>
</launch>
