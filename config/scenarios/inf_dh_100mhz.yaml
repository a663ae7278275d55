# Scenario "inf_dh_100mhz": 3GPP TR 38.901 InF-DH (dense clutter, high BS) at 5 GHz, SCS 30 kHz, 275 RBs (100 MHz, the paper's
# numerology of this carrier), LOS and NLOS links by ray casting through config/environments/factory_hall.yaml.
# Flat "key: value" YAML read by src/radio/toa_config.cpp (unknown keys are errors). Every key: unit, then [default].
name: inf_dh_100mhz

# --- numerology and DL-PRS (TS 38.211 §4.2, §7.4.1.7) ---
scs_khz: 30                 # subcarrier spacing [kHz] [120]
num_rb: 275                  # PRS bandwidth [resource blocks of 12 subcarriers] [275]; 12*num_rb <= fft_size
fft_size: 4096               # OFDM FFT size [samples]; sample rate = fft_size * scs [4096]
comb_size: 6                 # PRS comb size K_comb in {2,4,6,12} [-] [6]
num_symbols: 6               # PRS symbols L_PRS in {2,4,6,12}, multiple of comb_size [-] [6]
start_symbol: 0              # first PRS symbol l_start in the slot [-] [0]
slot: 0                      # slot number n_slot used in c_init [-] [0]
snr_db: 10.0                 # unused with link_budget: true; SNR per PRS resource element, channel normalised to unit power [dB] [10]
max_range_m: 100.0           # largest BS-receiver distance supported (CP check) [m] [60]
min_range_m: 0.5             # smallest BS-receiver distance accepted [m] [0.5]

# --- LOS channel (TR 38.901 Table 7.5-6 InF-LOS: log10 DS = log10(26 V/S + 14) - 9.35 = -7.421 for the
# 40 x 30 x 8 m hall of config/environments/factory_hall.yaml, V/S = 2.73 m; std 0.15; K 7 +- 8 dB; r_tau 2.7;
# zeta 4 dB; 25 clusters; decorrelation 10 m) ---
carrier_ghz: 5.0             # carrier frequency f [GHz] [78]
multipath: true              # false: single LOS tap of unit power [-] [true]
ds_mu_a: -7.421               # log10(DS/s) mean = a + b log10(f + f0) + c log10(h_BS) : a [-] [-7.7604]
ds_mu_b: 0               # ... b [-] [-0.1246]
ds_mu_c: 0                 # ... c [-] [0]
ds_freq_offset_ghz: 0.0       # ... f0 [GHz] [0]
ds_sigma_a: 0.15           # log10(DS/s) std = a + b log10(f) : a [-] [-0.0714]
ds_sigma_b: 0            # ... b [-] [0.0855]
kf_mu_a: 7.0                # K-factor mean = a + b log10(f) + c log10(h_BS) : a [dB] [5.32]
kf_mu_b: 0                # ... b [dB] [4.78]
kf_mu_c: 0                # ... c [dB] [0]
kf_sigma_a: 8.0             # K-factor std = a + b log10(f) : a [dB] [2.41]
kf_sigma_b: 0             # ... b [dB] [1.75]
rho_ds_kf: -0.5              # correlation of log10(DS) and K [-] [-0.5]
num_clusters: 25             # paths drawn per link: LOS + num_clusters-1 NLOS clusters (los_is_first_path) [-] [6]
los_is_first_path: true      # QuaDRiGa convention: LOS takes the zero-delay slot; false: TR 38.901 (NLOS cluster at 0 with the LOS) [-] [true]
num_subpaths: 20             # sub-paths per cluster [-] [10]
r_tau: 2.7                   # delay scaling r_tau [-] [4.7]
zeta_db: 4.0                 # per-cluster shadowing std [dB] [6.4]
ds_decorrelation_m: 10      # decorrelation distance of DS [m] [10]
kf_decorrelation_m: 10      # decorrelation distance of K [m] [5]
max_excess_delay_ns: 500    # clusters beyond this excess delay are dropped [ns] [250]
min_path_power_db: -40         # clusters below this power share are left out (LOS and NLOS channels) [dB] [-1000: all kept]


# --- link budget (docs/radio.md "Link budget"; TR 38.901 Table 7.4.1-1) ---
propagation: inf_dh              # path loss / LOS probability model: none, inh_office, inf_sl, inf_dl, inf_sh, inf_dh [-] [none]
link_budget: true                # SNR per RE from the link budget instead of snr_db [-] [false]
tx_power_dbm: 23.0               # BS transmit power over the carrier [dBm] [23] (deployment tx_power_dbm overrides)
bs_antenna_gain_dbi: 0.0         # BS antenna gain [dBi] [0] (deployment antenna_gain_dbi overrides)
ue_antenna_gain_dbi: 0.0         # receiver antenna gain [dBi] [0]
noise_figure_db: 9.0             # receiver noise figure [dB] [9]
shadow_fading: true              # log-normal shadow fading, spatially consistent [-] [true]
sf_decorrelation_los_m: 10       # SF decorrelation distance, LOS [m] [10] (Table 7.5-6)
sf_decorrelation_nlos_m: 10   # SF decorrelation distance, NLOS [m] [6] (Table 7.5-6)

# --- LOS / NLOS state ---
los_mode: geometry               # always, statistical (LOS probability of propagation), geometry (ray casting) [-] [always]
los_decorrelation_m: 1.0    # correlation distance of the LOS state, statistical mode [m] [10] (TR 38.901 §7.6.3.1)
environment: ../environments/factory_hall.yaml   # geometry mode: obstacles (path relative to this file) [-] [none]
inf_clutter_density: 0.6       # InF clutter density r (Table 7.2-4, dense: >= 40 %) [-] [0.4]
inf_clutter_size_m: 2.0         # typical clutter size d_clutter [m] [2]
inf_clutter_height_m: 6.0       # clutter height h_c [m] [6]

# --- NLOS channel (TR 38.901 Table 7.5-6, NLOS column; used on a blocked link) ---
nlos_ds_mu_a: -7.384             # log10(DS/s) mean = a + b log10(f + f0) [-]
nlos_ds_mu_b: 0             # ... b [-]
nlos_ds_freq_offset_ghz: 0.0   # ... f0 [GHz]
nlos_ds_sigma_a: 0.1900          # log10(DS/s) std at this carrier [-]
nlos_ds_sigma_b: 0               # ... b [-]
nlos_num_clusters: 25          # clusters [-]
nlos_num_subpaths: 20            # sub-paths per cluster [-]
nlos_r_tau: 3.0                  # delay scaling [-]
nlos_zeta_db: 3.0                # per-cluster shadowing std [dB]
nlos_ds_decorrelation_m: 10  # DS decorrelation distance [m]
nlos_excess_delay_lg_mu: -8.6    # extra delay of the first NLOS cluster, log10(dtau/s) mean (§7.6.9) [-] [-8.6]
nlos_excess_delay_lg_sigma: 0.1  # ... std [-] [0.1]
nlos_direct_path_loss_db: 30     # statistical mode: direct path below the clusters [dB] (> 60: none) [30]
nlos_multipath_sigma_m: 2.0    # multipath term of the sigma of an NLOS link [m] [0]

# --- clocks and measurement type (docs/radio.md "Clocks") ---
measurement_type: toa            # toa, pseudorange, tdoa, rtt [-] [toa]
tdoa_reference_bs: 0             # TDOA reference BS id (0: the first BS) [-] [0]
rx_clock_offset_ns: 0            # receiver clock offset at the first epoch [ns] [0]
rx_clock_drift_ppb: 0            # receiver clock drift [ppb] [0]
rx_clock_offset_rw_ns: 0         # offset random walk [ns/sqrt(s)] [0]
rx_clock_drift_rw_ppb: 0         # drift random walk [ppb/sqrt(s)] [0]
bs_sync_offset_std_ns: 0         # per-BS constant synchronisation error std [ns] [0]
bs_sync_jitter_ns: 0             # per-BS per-epoch synchronisation jitter std [ns] [0]
rtt_turnaround_us: 0             # RTT turnaround time [us] [0]

# --- detector (docs/radio.md, "threshold rule") ---
threshold_rel_peak_db: -13.0   # threshold relative to the strongest peak, amplitude [dB] [-13]
threshold_above_noise_db: 13.0 # threshold relative to the profile's noise rms, amplitude [dB] [13]
refine_iterations: 6           # Newton steps of the refined mode [-] [6]
spectral_window: none          # taper of the detection profile: none, hamming, blackman [-] [none]
multipath_sigma_m: 0.9        # multipath term of the sigma of a LOS link [m] [0]: about the median per-BS LOS std (docs/radio.md)
