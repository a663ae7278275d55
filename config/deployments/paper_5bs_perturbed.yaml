# The paper's BS1..BS5 (config/base_stations.yaml) as an imperfect survey: every coordinate moved by one draw of
# N(0, 0.3^2) m (std::mt19937_64 seed 7, x, y, z per station in file order: the draws of
# test/unit/test_measurement_models.cpp, BaseStationCalibrationFromPerturbedPositions), with position_sigma_m 0.3 so
# that the graph calibrates the positions. Generate the ranges from the true stations and give the estimator
# these (docs/measurement_models.md, "Base station calibration"):
#   scripts/offline_run --data data/euroc_V1_01_easy --bs-file config/deployments/paper_5bs_perturbed.yaml \
#     --true-bs-file config/base_stations.yaml --out DIR
# Keys: see config/base_stations.yaml.
base_stations:
  - {id: 1, position_m: [-9.836, -7.292, 2.262], prs_id: 1, comb_offset: 0, position_sigma_m: 0.3}
  - {id: 2, position_m: [6.741, 12.517, 3.437], prs_id: 2, comb_offset: 1, position_sigma_m: 0.3}
  - {id: 3, position_m: [24.879, -34.737, 3.845], prs_id: 3, comb_offset: 2, position_sigma_m: 0.3}
  - {id: 4, position_m: [-5.742, 8.556, 5.191], prs_id: 4, comb_offset: 3, position_sigma_m: 0.3}
  - {id: 5, position_m: [-3.647, -14.341, 5.567], prs_id: 5, comb_offset: 4, position_sigma_m: 0.3}
