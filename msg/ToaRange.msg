# One 5G NR time-of-arrival range from a base station (BS) to the receiver antenna.
uint32 bs_id                    # base station id, as in config/base_stations.yaml (1-based)
float64 range_m                 # measured range c * TOA [m]; NaN when detected is false
float64 sigma_m                 # 1-sigma of the range [m], as the detector reports it
float64 quality                 # detection quality: detected peak / detection threshold [-] (>= 1 when detected)
bool detected                   # false if no correlation peak passed the threshold
geometry_msgs/Point bs_position # BS antenna position in header.frame_id of the array [m]
float64 true_range_m            # true antenna-to-BS distance [m]; NaN on /toa (the estimator's input), set on /toa_truth
float64 error_m                 # range_m - true_range_m [m]; NaN when either is unknown
# --- measurement report (added fields; docs/radio.md "Measurement reports") ---
uint8 type                      # what range_m measures: 0 toa, 1 pseudorange, 2 tdoa (range difference to ref_bs_id), 3 rtt
uint32 ref_bs_id                # reference BS of a tdoa measurement (0 otherwise)
float64 snr_db                  # measured SNR per resource element of the detected path [dB]; NaN if not detected
float64 rsrp_dbm                # received power per resource element from the link budget [dBm]; NaN without one
bool first_is_strongest         # the detected (first) path is also the strongest correlation peak
# --- truth (set on /toa_truth only; NaN / false on /toa) ---
bool los                        # true line-of-sight state of the link
float64 first_path_excess_m     # true excess delay of the first propagation path over d / c, times c [m]
float64 rx_clock_offset_ns      # receiver clock offset at the epoch [ns]
float64 bs_clock_offset_ns      # BS synchronisation error at the epoch [ns]
