/// @file uwb_calibration.h
/// @brief Calibration from a recording at rest with ground truth (UTIL's static_twr_log00, docs/util_uwb.md): the
///        per-station constant range bias (measured - true range, the deployment's range_bias_m) and the IMU's
///        white-noise densities. ROS-free; scripts/calibrate_uwb is the tool.
#pragma once

#include <cstdio>
#include <functional>
#include <map>
#include <string>
#include <optional>
#include <vector>

#include "toa_imu_localization/common/deployment.h"
#include "toa_imu_localization/common/types.h"

namespace til {
namespace pipeline {

/// The range error statistics of one station: e = measured - true range.
struct RangeBiasStats {
  int bs_id = 0;
  size_t count = 0;            ///< ranges with ground truth (kToa only)
  double median_m = NAN;       ///< the bias estimate: median of e [m]
  double mean_m = NAN;         ///< mean of e [m]
  double robust_std_m = NAN;   ///< 1.4826 x median absolute deviation of e (the inlier spread) [m]
  size_t outliers = 0;         ///< |e - median| > 1 m
};

/// Range error per station of the kToa ranges in ranges, against the antenna's true position: the ground truth
/// interpolated at the range's stamp (no ground truth within max_gt_gap_s: the range is not used) plus
/// R_world_body * lever_arm_body_m. Stations with no usable range are left out.
std::map<int, RangeBiasStats> rangeBiasStats(const std::vector<RangeMeasurement>& ranges, const Trajectory& gt,
                                             const std::vector<StationConfig>& stations, const Vec3& lever_arm_body_m,
                                             double max_gt_gap_s = 0.05);

/// stations with range_bias_m set to the median of their statistics; a station without statistics gets
/// fill_missing_m if it is given (e.g. the mean of the others) or stays without a bias.
std::vector<StationConfig> withRangeBiases(const std::vector<StationConfig>& stations,
                                           const std::map<int, RangeBiasStats>& stats,
                                           std::optional<double> fill_missing_m);

/// White-noise densities of an IMU at rest, per axis and as the largest of the three axes.
struct ImuWhiteNoise {
  double rate_hz = NAN;         ///< 1 / median sample interval
  Vec3 gyro_density = Vec3::Constant(NAN);  ///< [rad/s/sqrt(Hz)]
  Vec3 acc_density = Vec3::Constant(NAN);   ///< [m/s^2/sqrt(Hz)]
  Vec3 gyro_allan_1s = Vec3::Constant(NAN); ///< Allan deviation at tau = 1 s [rad/s] (white noise N: N / sqrt(1 s))
  Vec3 acc_allan_1s = Vec3::Constant(NAN);  ///< [m/s^2]
  /// Upper bounds of the bias random walks from the Allan deviation at the longest tau with 9 clusters:
  /// sigma(tau) >= K sqrt(tau / 3) (IEEE Std 952-1997, rate random walk).
  Vec3 gyro_random_walk_bound = Vec3::Constant(NAN);  ///< [rad/s^2/sqrt(Hz)]
  Vec3 acc_random_walk_bound = Vec3::Constant(NAN);   ///< [m/s^3/sqrt(Hz)]
  double tau_max_s = NAN;
};

/// Densities from samples at rest: the discrete white-noise std of each axis is the std of the first differences
/// over sqrt(2) (a constant or slowly drifting bias cancels), and density = std x sqrt(median dt) (a white
/// noise of density N sampled every dt has std N / sqrt(dt)). Needs at least 100 samples (else
/// std::invalid_argument).
ImuWhiteNoise imuWhiteNoise(const std::vector<ImuSample>& imu);

/// Overlapping-free Allan deviation of x sampled every dt, at cluster length m samples (tau = m dt); NaN if fewer
/// than 2 clusters.
double allanDeviation(const std::vector<double>& x, size_t m);

/// What scripts/calibrate_uwb does, for a UTIL folder recorded at rest with ground truth.
struct UwbCalibrationOptions {
  std::string data;     ///< the folder (imu.csv, gt_pose.csv, anchors.csv, twr.csv)
  std::string out;      ///< the deployment file to write (the anchors with range_bias_m)
  std::string config;   ///< settings file with lever_arm_body_m and offline_run: groundtruth_latency_s
  std::optional<Vec3> lever_arm_body_m;  ///< overrides the settings file's
  std::string missing = "mean";  ///< an anchor without ranges: the mean bias of the others (mean) or none (none)
  std::string report;   ///< also write the figures as JSON here (empty: no)
};
/// Calibrates the range biases and the IMU's white-noise densities, writes o.out (and o.report), prints the table
/// to out; warnings of the reader go to warn. Throws std::exception with the reason on any failure.
void calibrateUwb(const UwbCalibrationOptions& o, std::FILE* out, const std::function<void(const std::string&)>& warn);

}  // namespace pipeline
}  // namespace til
