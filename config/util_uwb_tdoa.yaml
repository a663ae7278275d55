# Settings for the UTIL UWB TDOA flights (docs/util_uwb.md): config/util_uwb.yaml, the two-way-ranging settings,
# with three changes tuned on const3_tdoa2_obs1 (docs/util_uwb.md, "TDOA"): range sigma 0.2 m (the TDOA inlier
# spread is 0.11-0.34 m, SOURCE.md), accelerometer bias walk 1e-4 and a 6-sigma gate.
#
# Settings for the UTIL UWB flights (docs/util_uwb.md): scripts/offline_run --config FILE, and the estimator node
# (launch/util_uwb.launch loads it). Keys: those of --set (the graph's estimator keys of config/estimator.yaml, which
# also give the baselines their node grid, input checks and IMU noise, and the input sequencer's); offline_run's
# own keys under offline_run: (the nodes ignore that map). The project's global defaults stay those of the EuRoC /
# 5G cases; only this file changes them for UWB. Tuned on flight_twr_obs1 itself (the only two-way-ranging
# flight): docs/util_uwb.md has the sweep.
#
# Body origin to UWB tag antenna, body frame FLU (the dataset's SOURCE.md) [m]
lever_arm_body_m: [-0.01245, 0.00127, 0.0908]
# The two-way ranges arrive asynchronously (8 anchors round robin, about 80 Hz in all): nodes at 50 Hz, each range
# attached to the nearest node (at most 10 ms away: about 1 cm of motion at the flight's speeds).
node_rate_hz: 50.0
range_time_tolerance_s: 0.00999
# The input sequencer holds each IMU sample for the range epoch at or before it (the node rate, not 5 Hz), and
# for the ranges up to 20 ms after it: those within the tolerance after a node then reach the estimator before the
# node is updated (without it the filters drop about half the ranges as range_too_late; graph 0.070 / 0.127 m).
toa_rate_hz: 50.0
toa_hold_extra_s: 0.02
# Self-initialisation (init_mode auto, docs/util_uwb.md "No ground truth at run time"): the first 0.5 s in
# which the vehicle is still gives roll, pitch and the gyro bias, the ranges of that window the position, and the
# heading is searched over 8 hypotheses; no ground truth and no heading from the user. The ground truth, when the
# folder has it, only evaluates the run.
init_mode: auto
static_window_s: 0.5
# IMU white noise: the static log's densities (gyro 3.1e-4 rad/s/sqrt(Hz), acc 2.7e-3 m/s^2/sqrt(Hz), largest
# axis) describe the sensor at rest, not a vibrating vehicle: pilot flights of the same vehicle read up to 3 m/s^2
# rms of vibration above 5 Hz. The floor is raised to 0.1 m/s^2/sqrt(Hz) and 3e-3 rad/s/sqrt(Hz) for every flight,
# and the online adaptation (imu_noise_adaptation) raises the accelerometer's further, up to 10x, while the range
# innovations are larger than predicted (docs/util_uwb.md, "What is estimated from the flight"). The gyro's stays:
# vibration rectifies on the accelerometer, not on the gyro, and the gyro bias measured over the still window is
# held by a 0.005 rad/s prior (auto_gyro_bias_sigma_radps).
gyro_noise_density: 3.0e-3
acc_noise_density: 0.1
imu_noise_adaptation: true
imu_noise_max_scale: 10.0
# The downward laser (tof.csv, about 23 Hz): a height factor over the floor (backend/height_factor.h), ranges up to
# 4 m (the ranger's reach), sigma 2 cm, Cauchy at 3 sigma against obstacles under the vehicle.
max_height_range_m: 4.0
# Accelerometer bias random walk: 1e-3 (the EuRoC default 3e-3 gave 0.070 / 0.150 m, 1e-2 0.076 / 0.180 m).
acc_random_walk: 1.0e-4
# Ranges: sigma from the in-flight residual spread after the bias calibration (6-16 cm, anchor 6 about 29 cm),
# a Cauchy kernel for the non-line-of-sight tails (Huber at 3 sigma: 0.10 m smoothed), and a loose gate.
range_robust_kernel: cauchy
range_gate_sigmas: 6.0
# The final refinement stops once an iteration lowers the cost by less than 1e-5 relatively (GTSAM's
# relativeErrorTol default). With 8 anchors the estimate it stops at is the full one's within 0.2 % ATE, in 30-60 %
# less time (docs/realtime.md, "The final refinement"); off by default, since on the 5G V1_01 runs with 2 BSs the
# cost keeps falling along unobservable directions and the estimate depends on where it stops.
refine_cost_tolerance: 1.0e-5
# The anchors' surveyed positions are constants, not variables held by a 1 mm prior: every range touches two
# anchors, so as variables all 8 sit in every node's separator (24 of a frontal matrix's 55 rows). As constants
# the same flights run 1.3-2.3x faster with the smoothed ATE within 1.3 % (docs/realtime.md, "Fixed stations").
# A deployment's station with a position_sigma_m of its own (calibrate_uwb) stays a variable.
fixed_stations: true
offline_run:
  range_sigma_m: 0.2           # sigma_m of every recorded range (also util_uwb_to_bag's) [m]
  groundtruth_latency_s: 0.004 # the ground truth's lag behind the IMU, removed from its stamps [s]
  airborne_height_m: 0.1       # airborne above the floor level + this [m]
