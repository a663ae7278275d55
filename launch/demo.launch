<!-- The demo: the embedded synthetic EuRoC-like flight as a bag (scripts/demo writes it), both nodes, RViz unless
     headless:=true. -->
<launch>
  <arg name="bag" default="$(find toa_imu_localization)/results/demo/synthetic.bag"/>
  <arg name="headless" default="false"/>
  <arg name="output_dir" default="$(find toa_imu_localization)/results/demo"/>
  <arg name="scenario" default="mmmagic_indoor_los"/>
  <arg name="bs_file" default="$(find toa_imu_localization)/config/base_stations.yaml"/>  <!-- deployment file, passed to every node -->
  <arg name="num_bs" default="0"/>  <!-- the first K stations of bs_file; 0: all -->
  <arg name="mode" default="paper"/>
  <arg name="rate" default="1.0"/>
  <include file="$(find toa_imu_localization)/launch/euroc.launch">
    <arg name="bag" value="$(arg bag)"/>
    <arg name="headless" value="$(arg headless)"/>
    <arg name="output_dir" value="$(arg output_dir)"/>
    <arg name="scenario" value="$(arg scenario)"/>
    <arg name="bs_file" value="$(arg bs_file)"/>
    <arg name="num_bs" value="$(arg num_bs)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="rate" value="$(arg rate)"/>
  </include>
</launch>
