<!-- Both nodes on a EuRoC-style bag (official V1_01_easy.bag or scripts/euroc_to_bag output), played with the
     bag clock. headless:=true runs without RViz and exits when the bag ends, writing the outputs to output_dir.
     baselines:=true also starts pf_node and eskf_node (outputs in output_dir/pf and output_dir/eskf if set). -->
<launch>
  <arg name="bag"/>
  <arg name="scenario" default="mmmagic_indoor_los"/>
  <arg name="bs_file" default="$(find toa_imu_localization)/config/base_stations.yaml"/>  <!-- deployment file, passed to every node -->
  <arg name="num_bs" default="0"/>  <!-- the first K stations of bs_file; 0: all -->
  <arg name="mode" default="paper"/>
  <arg name="seed" default="1"/>
  <arg name="rate" default="1.0"/>
  <arg name="headless" default="false"/>
  <arg name="output_dir" default=""/>
  <arg name="play_delay_s" default="2.0"/>
  <arg name="baselines" default="false"/>
  <!-- fault spec for the generator's ranges (outliers, outages; docs/faults.md). IMU and ground-truth faults are
       in the bag (scripts/euroc_to_bag with the option fault) -->
  <arg name="faults" default=""/>
  <arg name="play" default="true"/>  <!-- false: no rosbag play here (the caller plays the bag, e.g. twice) -->
  <!-- rosbag play's outgoing queue per topic [msgs]: a fast playback (-r 100 and more) puts the whole bag in flight
       at once; its default, 100, drops messages before any subscriber sees them -->
  <arg name="play_queue" default="100000"/>
  <!-- rosbag play runs with keep-alive: a player that exits after its last message loses what its queue still holds,
       unseen (no gap follows it); the estimator's idle exit ends a headless launch -->
  <param name="use_sim_time" value="true"/>
  <include file="$(find toa_imu_localization)/launch/toa_generator.launch">
    <arg name="scenario" value="$(arg scenario)"/>
    <arg name="bs_file" value="$(arg bs_file)"/>
    <arg name="num_bs" value="$(arg num_bs)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="faults" value="$(arg faults)"/>
  </include>
  <include file="$(find toa_imu_localization)/launch/estimator.launch">
    <arg name="bs_file" value="$(arg bs_file)"/>
    <arg name="num_bs" value="$(arg num_bs)"/>
    <arg name="output_dir" value="$(arg output_dir)"/>
    <!-- headless: the estimator ends the launch once the bag is over (after writing its outputs) -->
    <arg name="exit_when_idle_s" value="3.0" if="$(arg headless)"/>
    <arg name="required" value="true" if="$(arg headless)"/>
  </include>
  <group if="$(arg baselines)">
    <include file="$(find toa_imu_localization)/launch/pf.launch">
      <arg name="bs_file" value="$(arg bs_file)"/>
      <arg name="num_bs" value="$(arg num_bs)"/>
      <arg name="output_dir" value="$(arg output_dir)/pf" unless="$(eval arg('output_dir') == '')"/>
      <arg name="exit_when_idle_s" value="3.0" if="$(arg headless)"/>
    </include>
    <include file="$(find toa_imu_localization)/launch/eskf.launch">
      <arg name="bs_file" value="$(arg bs_file)"/>
      <arg name="num_bs" value="$(arg num_bs)"/>
      <arg name="output_dir" value="$(arg output_dir)/eskf" unless="$(eval arg('output_dir') == '')"/>
      <arg name="exit_when_idle_s" value="3.0" if="$(arg headless)"/>
    </include>
  </group>
  <node if="$(arg play)" pkg="rosbag" type="play" name="player" output="screen"
        args="--clock --quiet --keep-alive -d $(arg play_delay_s) -r $(arg rate) --queue=$(arg play_queue) $(arg bag)"/>
  <node unless="$(arg headless)" pkg="rviz" type="rviz" name="rviz"
        args="-d $(find toa_imu_localization)/rviz/toa_imu_localization.rviz"/>
</launch>
