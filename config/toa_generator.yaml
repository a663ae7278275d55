# toa_generator_node parameters (private namespace). Every key is optional; the value shown is the default.
# Units in [brackets]. Loaded by launch/toa_generator.launch; unknown keys and wrong types stop the node with a list.
scenario: mmmagic_indoor_los        # config/scenarios/NAME.yaml: quadriga_industrial_los | 3gpp_38901_indoor_los | mmmagic_indoor_los
# scenario_dir: <package>/config/scenarios   # folder of the scenario YAMLs [path] (default: the package's)
mode: paper                         # peak detection: paper (integer sample, as the paper) | refined (sub-sample)
seed: 1                             # run seed of the channel and noise streams [-] [1]
rate_hz: 5.0                        # TOA epoch rate; epochs at t_first + k / rate_hz [Hz] [5.0, the paper]
num_bs: 0                           # use the first K stations of bs_file; 0: all of them [-] [0]
bs_ids: []                          # explicit BS id list, e.g. [1, 2, 4]; overrides num_bs when not empty [-] [[]]
# bs_file: <package>/config/base_stations.yaml   # deployment file: BS ids, positions, PRS ids, comb offsets [path]
antenna_in_body_m: [0.0, 0.0, 0.0]  # receiver antenna offset in the body frame [m] [0 0 0]
ground_truth_topic: /vicon/firefly_sbx/firefly_sbx  # ground-truth input topic [-]
ground_truth_type: transform        # transform (geometry_msgs/TransformStamped) | pose (PoseStamped) | odometry (nav_msgs/Odometry)
ground_truth_is_marker: true        # the input is the Vicon marker pose: body = marker * T_BS^-1 [bool] [true]
# Marker-to-body extrinsic T_BS of EuRoC vicon0/sensor.yaml, row-major 4x4 (p_body = T_BS p_marker) [m, -]
vicon_T_BS: [0.33638, -0.01749, 0.94156, 0.06901, -0.02078, -0.99972, -0.01114, -0.02781,
             0.94150, -0.01582, -0.33665, -0.12395, 0.0, 0.0, 0.0, 1.0]
frame_id: map                       # frame of the BS positions, written into the TOA headers [-] [map]
toa_topic: /toa                     # output: toa_imu_localization/ToaRangeArray, truth fields NaN [-] [/toa]
truth_topic: /toa_truth             # output: the same ranges with true range and error filled [-] [/toa_truth]
max_gt_gap_s: 0.05                  # skip an epoch whose bracketing ground-truth poses are further apart [s] [0.05]
faults: ""                          # fault spec on the published ranges (outliers, outages; docs/faults.md) [-] [""]
reset_on_time_jump_s: 1.0           # a ground-truth stamp this far back (bag --loop) restarts the grid [s] [1.0]
missing_topic_warn_s: 5.0           # warn when the ground truth is silent this long (wall time) [s] [5.0]
