# Scenario "quadriga_industrial_los": QuaDRiGa-Industrial-LOS, 5 GHz, 100 MHz (paper Table I). Flat "key: value" YAML read by
# src/radio/toa_config.cpp (unknown keys are errors). Every key: unit, then [default of the C++ struct].
name: quadriga_industrial_los                    # scenario name, used in outputs [file stem]

# --- numerology and DL-PRS (TS 38.211 §4.2, §7.4.1.7) ---
scs_khz: 30                 # subcarrier spacing [kHz] [120]
num_rb: 275                  # PRS bandwidth [resource blocks of 12 subcarriers] [275]; 12*num_rb <= fft_size
fft_size: 4096               # OFDM FFT size [samples]; sample rate = fft_size * scs [4096]
comb_size: 6                 # PRS comb size K_comb in {2,4,6,12} [-] [6]
num_symbols: 6               # PRS symbols L_PRS in {2,4,6,12}, multiple of comb_size [-] [6]
start_symbol: 0              # first PRS symbol l_start in the slot [-] [0]
slot: 0                      # slot number n_slot used in c_init [-] [0]
snr_db: 10.0                 # SNR per PRS resource element, channel normalised to unit power [dB] [10]
max_range_m: 100.0           # largest BS-receiver distance supported (CP check) [m] [60]
min_range_m: 0.5             # smallest BS-receiver distance accepted [m] [0.5]

# --- channel (QuaDRiGa_Industrial_LOS.conf; f in GHz, h_BS = BS z in m) ---
carrier_ghz: 5.0             # carrier frequency f [GHz] [78]
multipath: true              # false: single LOS tap of unit power [-] [true]
ds_mu_a: -8.3               # log10(DS/s) mean = a + b log10(f + f0) + c log10(h_BS) : a [-] [-7.7604]
ds_mu_b: 1.26               # ... b [-] [-0.1246]
ds_mu_c: 0.49                 # ... c [-] [0]
ds_freq_offset_ghz: 0       # ... f0 [GHz] [0]
ds_sigma_a: 0.09           # log10(DS/s) std = a + b log10(f) : a [-] [-0.0714]
ds_sigma_b: 0.07            # ... b [-] [0.0855]
kf_mu_a: 7.8                # K-factor mean = a + b log10(f) + c log10(h_BS) : a [dB] [5.32]
kf_mu_b: -7.3                # ... b [dB] [4.78]
kf_mu_c: -7.7                # ... c [dB] [0]
kf_sigma_a: 1.8             # K-factor std = a + b log10(f) : a [dB] [2.41]
kf_sigma_b: 2.6             # ... b [dB] [1.75]
rho_ds_kf: -0.5              # correlation of log10(DS) and K [-] [-0.5]
num_clusters: 25             # paths drawn per link: LOS + num_clusters-1 NLOS clusters (los_is_first_path) [-] [6]
los_is_first_path: true      # QuaDRiGa convention: LOS takes the zero-delay slot; false: TR 38.901 (NLOS cluster at 0 with the LOS) [-] [true]
num_subpaths: 20             # sub-paths per cluster [-] [10]
r_tau: 2.7                   # delay scaling r_tau [-] [4.7]
zeta_db: 4.0                 # per-cluster shadowing std [dB] [6.4]
ds_decorrelation_m: 50      # decorrelation distance of DS [m] [10]
kf_decorrelation_m: 32      # decorrelation distance of K [m] [5]
max_excess_delay_ns: 1000    # clusters beyond this excess delay are dropped [ns] [250]

# --- detector (docs/radio.md, "threshold rule") ---
threshold_rel_peak_db: -13.0   # threshold relative to the strongest peak, amplitude [dB] [-13]
threshold_above_noise_db: 13.0 # threshold relative to the profile's noise rms, amplitude [dB] [13]
refine_iterations: 6           # Newton steps of the refined mode [-] [6]
spectral_window: none          # taper of the detection profile: none, hamming, blackman [-] [none]
multipath_sigma_m: 0.80        # multipath term of the per-measurement sigma [m] [0]
