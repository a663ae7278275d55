# Deployment: the base stations (5G NR transmission points) of the scene, read by every tool (--bs-file) and every
# node (bs_file) through one loader (include/toa_imu_localization/common/deployment.h).
# This file is the default deployment: the paper's BS1..BS5 in the Vicon/world frame (PAPER_FACTS.md item 2).
# "K BSs" (--num-bs K, num_bs) means the first K entries below, in file order.
#
# One entry per station, keys:
#   id                id of the station, an integer >= 1, unique in the file; ranges and outputs use it [-]
#   position_m        antenna position [x, y, z] in the world frame (z up), finite [m]
#   prs_id            PRS sequence ID n_ID^PRS in 0..4095 (TS 38.211 §7.4.1.7.2) [-]
#   comb_offset       PRS comb offset k_offset in 0..comb_size-1 of the scenario (comb_size 6 in config/scenarios;
#                     at most 11). Two stations may not share the same (prs_id, comb_offset) pair: their PRS would
#                     not be separable [-]
#   position_sigma_m  optional: 1-sigma uncertainty of each position coordinate, > 0 [m] [absent: exactly known]
#   clock_offset_ns   optional: transmit clock offset of the station [ns] [absent: 0]; added to the BS synchronisation error
#                     of the radio layer's clock model (scenario keys bs_sync_*)
#   range_bias_m      optional: calibrated constant range bias, measured = true + bias [m] [absent: 0]
#   tx_power_dbm      optional: transmit power over the carrier, 0..60, used by a scenario with link_budget: true
#                     [dBm] [absent: the scenario's tx_power_dbm]
#   antenna_gain_dbi  optional: BS antenna gain, -40..40, used with link_budget: true [dBi] [absent: the scenario's
#                     bs_antenna_gain_dbi]
# Any other key is an error that names the file, line and entry.
base_stations:
  - {id: 1, position_m: [-10.0, -7.0, 2.0], prs_id: 1, comb_offset: 0}
  - {id: 2, position_m: [7.0, 13.0, 3.0], prs_id: 2, comb_offset: 1}
  - {id: 3, position_m: [25.0, -35.0, 4.0], prs_id: 3, comb_offset: 2}
  - {id: 4, position_m: [-6.0, 9.0, 5.0], prs_id: 4, comb_offset: 3}
  - {id: 5, position_m: [-4.0, -14.0, 6.0], prs_id: 5, comb_offset: 4}
