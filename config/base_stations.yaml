# Base-station set of the radio layer: the paper's BS1..BS5 in the Vicon/world frame (PAPER_FACTS.md item 2).
# Flat "key: value" YAML read by src/radio/toa_config.cpp (unknown keys are errors). "K BSs" means BS1..BSK.
# Each BS has its own PRS sequence ID and comb offset so that the BSs are separable (TS 38.211 §7.4.1.7).
num_base_stations: 5          # number of bsN_* entries [-] [5]
bs1_position_m: [-10.0, -7.0, 2.0]   # BS1 antenna position in the world frame [m] [paper]
bs1_prs_id: 1                 # BS1 PRS sequence ID n_ID in 0..4095 [-] [1]
bs1_comb_offset: 0            # BS1 comb offset k_offset in 0..comb_size-1 [-] [0]
bs2_position_m: [7.0, 13.0, 3.0]     # BS2 position [m] [paper]
bs2_prs_id: 2                 # BS2 PRS ID [-] [2]
bs2_comb_offset: 1            # BS2 comb offset [-] [1]
bs3_position_m: [25.0, -35.0, 4.0]   # BS3 position [m] [paper]
bs3_prs_id: 3                 # BS3 PRS ID [-] [3]
bs3_comb_offset: 2            # BS3 comb offset [-] [2]
bs4_position_m: [-6.0, 9.0, 5.0]     # BS4 position [m] [paper]
bs4_prs_id: 4                 # BS4 PRS ID [-] [4]
bs4_comb_offset: 3            # BS4 comb offset [-] [3]
bs5_position_m: [-4.0, -14.0, 6.0]   # BS5 position [m] [paper]
bs5_prs_id: 5                 # BS5 PRS ID [-] [5]
bs5_comb_offset: 4            # BS5 comb offset [-] [4]
