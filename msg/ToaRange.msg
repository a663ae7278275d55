# One 5G NR time-of-arrival range from a base station (BS) to the receiver antenna.
uint32 bs_id                    # base station id, as in config/base_stations.yaml (1-based)
float64 range_m                 # measured range c * TOA [m]; NaN when detected is false
float64 sigma_m                 # 1-sigma of the range [m], as the detector reports it
float64 quality                 # detection quality: detected peak / detection threshold [-] (>= 1 when detected)
bool detected                   # false if no correlation peak passed the threshold
geometry_msgs/Point bs_position # BS antenna position in header.frame_id of the array [m]
float64 true_range_m            # true antenna-to-BS distance [m]; NaN on /toa (the estimator's input), set on /toa_truth
float64 error_m                 # range_m - true_range_m [m]; NaN when either is unknown
