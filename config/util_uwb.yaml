# Settings of scripts/offline_run --config for the UTIL UWB flights (docs/util_uwb.md). Keys: those of --set (the
# graph's estimator keys, config/estimator.yaml, and the input sequencer's), plus range_sigma_m,
# groundtruth_latency_s and airborne_height_m of offline_run. The project's global defaults stay those of the
# EuRoC / 5G cases; only this file changes them for UWB.
#
# Body origin to UWB tag antenna, body frame FLU (the dataset's SOURCE.md) [m]
lever_arm_body_m: [-0.01245, 0.00127, 0.0908]
# The two-way ranges arrive asynchronously (8 anchors round robin, about 80 Hz in all): nodes at 50 Hz, each range
# attached to the nearest node (at most 10 ms away, about 1 cm of motion at the flights' speeds).
node_rate_hz: 50.0
range_time_tolerance_s: 0.00999
# The input sequencer holds each IMU sample for the range epoch at or before it: the ranges' rate, not 5 Hz.
toa_rate_hz: 50.0
range_sigma_m: 0.1
groundtruth_latency_s: 0.004
airborne_height_m: 0.1
