# Example deployment (format and keys: config/base_stations.yaml): six base stations on a 9 x 9 m square around
# the EuRoC Vicon room (the V1_01 flight stays within x -2.3..2.1, y -2.5..3.3, z 0.9..1.9 m), at six different
# heights (0.3..3.5 m) so that the height of the drone is observable. Used by test/scripts/test_offline_run_deployment.sh:
#   scripts/offline_run --data data/euroc_V1_01_easy --bs-file config/deployments/square_6bs.yaml --out DIR
base_stations:
  - {id: 1, position_m: [-4.5, -4.5, 0.5], prs_id: 11, comb_offset: 0}
  - {id: 2, position_m: [4.5, -4.5, 3.0], prs_id: 12, comb_offset: 1}
  - {id: 3, position_m: [4.5, 4.5, 1.0], prs_id: 13, comb_offset: 2}
  - {id: 4, position_m: [-4.5, 4.5, 2.5], prs_id: 14, comb_offset: 3}
  - {id: 5, position_m: [0.0, -4.5, 3.5], prs_id: 15, comb_offset: 4, position_sigma_m: 0.01}
  - {id: 6, position_m: [0.0, 4.5, 0.3], prs_id: 16, comb_offset: 5, clock_offset_ns: 0.0}
