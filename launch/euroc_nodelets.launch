<!-- euroc.launch with the TOA generator and the estimator as nodelets in one manager (one process): the same
     classes, parameters, topics and outputs as toa_generator_node and estimator_node. headless:=true runs without
     RViz and ends when the bag is over (the estimator's idle exit shuts the manager down after writing its
     outputs to output_dir). -->
<launch>
  <arg name="bag"/>
  <arg name="scenario" default="mmmagic_indoor_los"/>
  <arg name="bs_file" default="$(find toa_imu_localization)/config/base_stations.yaml"/>  <!-- deployment file, passed to both nodelets -->
  <arg name="num_bs" default="0"/>  <!-- the first K stations of bs_file; 0: all -->
  <arg name="mode" default="paper"/>
  <arg name="seed" default="1"/>
  <arg name="rate" default="1.0"/>
  <arg name="headless" default="false"/>
  <arg name="output_dir" default=""/>
  <arg name="play_delay_s" default="2.0"/>
  <arg name="faults" default=""/>  <!-- fault spec on the published ranges (docs/faults.md); "": none -->
  <arg name="play" default="true"/>  <!-- false: no rosbag play here -->
  <arg name="manager" default="til_manager"/>
  <param name="use_sim_time" value="true"/>
  <node pkg="nodelet" type="nodelet" name="$(arg manager)" args="manager" output="screen" required="$(arg headless)"/>
  <node pkg="nodelet" type="nodelet" name="toa_generator_node" output="screen"
        args="load toa_imu_localization/ToaGeneratorNodelet $(arg manager)">
    <rosparam command="load" file="$(find toa_imu_localization)/config/toa_generator.yaml"/>
    <param name="scenario_dir" value="$(find toa_imu_localization)/config/scenarios"/>
    <param name="bs_file" value="$(arg bs_file)"/>
    <param name="scenario" value="$(arg scenario)"/>
    <param name="num_bs" value="$(arg num_bs)"/>
    <param name="mode" value="$(arg mode)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="faults" type="str" value="$(arg faults)"/>
  </node>
  <node pkg="nodelet" type="nodelet" name="estimator_node" output="screen"
        args="load toa_imu_localization/EstimatorNodelet $(arg manager)">
    <rosparam command="load" file="$(find toa_imu_localization)/config/estimator.yaml"/>
    <param name="bs_file" value="$(arg bs_file)"/>
    <param name="num_bs" value="$(arg num_bs)"/>
    <param name="output_dir" value="$(arg output_dir)"/>
    <param name="exit_when_idle_s" value="3.0" if="$(arg headless)"/>
  </node>
  <node if="$(arg play)" pkg="rosbag" type="play" name="player" output="screen"
        args="--clock --quiet --keep-alive -d $(arg play_delay_s) -r $(arg rate) --queue=100000 $(arg bag)"/>
  <node unless="$(arg headless)" pkg="rviz" type="rviz" name="rviz"
        args="-d $(find toa_imu_localization)/rviz/toa_imu_localization.rviz"/>
</launch>
