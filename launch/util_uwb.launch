<!-- The estimator node on a UTIL UWB bag (scripts/util_uwb_to_bag; docs/util_uwb.md), played with the bag clock.
     The graph's and sequencer's UWB settings come from config:=FILE (default config/util_uwb.yaml; TDOA bags:
     config/util_uwb_tdoa.yaml) (the node ignores its offline_run: map); bs_file should be the deployment written by scripts/calibrate_uwb (the node removes its
     range_bias_m). headless:=true exits when the bag ends, writing the outputs to output_dir. -->
<launch>
  <arg name="bag"/>
  <arg name="bs_file"/>
  <arg name="config" default="$(find toa_imu_localization)/config/util_uwb.yaml"/>
  <arg name="rate" default="1.0"/>
  <arg name="output_dir" default=""/>
  <arg name="play_delay_s" default="2.0"/>
  <param name="use_sim_time" value="true"/>
  <node pkg="toa_imu_localization" type="estimator_node" name="estimator_node" output="screen" required="true">
    <rosparam command="load" file="$(find toa_imu_localization)/config/estimator.yaml"/>
    <rosparam command="load" file="$(arg config)"/>
    <param name="bs_file" value="$(arg bs_file)"/>
    <!-- the downward laser of the bag (tof.csv), as offline_run uses it: the height factor -->
    <param name="height_topic" value="/tof"/>
    <param name="ground_truth_is_marker" value="false"/>
    <param name="output_dir" value="$(arg output_dir)"/>
    <param name="exit_when_idle_s" value="3.0"/>
  </node>
  <node pkg="rosbag" type="play" name="player" output="screen"
        args="--clock --quiet --keep-alive -d $(arg play_delay_s) -r $(arg rate) --queue=100000 $(arg bag)"/>
</launch>
