/// @file consistency.h
/// @brief Monte-Carlo covariance consistency of the graph estimator on the synthetic flight (no ROS): NEES of the
///        online (newest node) and smoothed position covariances, and the posterior Cramer-Rao bound (PCRB) as the
///        limit of the smoothed error. Used by tools/consistency.cpp and test/unit/test_consistency.cpp.
///
/// NEES (normalised estimation error squared, Bar-Shalom, Li, Kirubarajan, "Estimation with Applications to
/// Tracking and Navigation", 2001, sec. 5.4): eps = e^T P^-1 e with e = p_est - p_true and P the estimator's
/// 3x3 marginal position covariance (world frame, the dp block of the pose tangent [dtheta_body, dp_world]). For a
/// consistent estimator eps ~ chi2(3), E[eps] = 3; the average of K independent samples times K is chi2(3K).
///
/// PCRB: the information matrix of the same factor graph (same factors, same measurements, same priors),
/// linearised at the TRUE trajectory (true poses, velocities, biases; true base station positions), J = sum A^T A;
/// the bound on the position error of node i is the position block of J^-1 (Van Trees, "Detection, Estimation and
/// Modulation Theory I", 1968; Tichavsky, Muravchik, Nehorai, IEEE TSP 46(5), 1998, for the smoothing form). It is
/// computed with the smoother's own machinery on a copy of the graph that is never relinearised, so its
/// marginalCovariance is taken exactly at the truth.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "toa_imu_localization/common/deployment.h"
#include "toa_imu_localization/sim/synthetic.h"
#include "toa_imu_localization/estimation/estimator.h"

namespace til {
namespace pipeline {

struct ConsistencyOptions {
  std::vector<StationConfig> stations;  ///< loadStations(bs_file, num_bs); required
  double duration_s = 30.0;             ///< synthetic flight length [s]
  double range_sigma_m = 0.18;          ///< Gaussian range noise (and the factors' sigma) [m]
  int node_stride = 1;                  ///< smoothed NEES and PCRB on every node_stride-th node (1: all)
  EstimatorParams estimator;            ///< defaults; base_stations is set from stations
};

/// One position error with its covariance.
struct NeesSample {
  size_t node = 0;
  double t_s = 0.0;          ///< relative to the first node [s]
  double nees = 0.0;         ///< e^T P^-1 e
  double err2_m2 = 0.0;      ///< |e|^2
  double trace_m2 = 0.0;     ///< trace P
  double pcrb_trace_m2 = 0.0;  ///< trace of the PCRB position block (smoothed samples only; 0 otherwise)
  double err_z_m2 = 0.0;       ///< squared height error (smoothed samples only; 0 otherwise)
  double pcrb_z_m2 = 0.0;      ///< the PCRB's height variance (smoothed samples only; 0 otherwise)
};

struct SeedConsistency {
  std::uint64_t seed = 0;
  size_t num_nodes = 0;
  std::vector<NeesSample> online;    ///< newest node right after each update (the odometry covariance)
  std::vector<NeesSample> smoothed;  ///< every node_stride-th node after the final refinement
  double mean_nees_online = 0.0, mean_nees_smoothed = 0.0;
  double ate_smoothed_m = 0.0;  ///< RMS |e| over the smoothed samples
  double ate_online_m = 0.0;    ///< RMS |e| over the online samples
  double sqrt_pcrb_m = 0.0;     ///< sqrt(mean trace PCRB) over the smoothed samples
  double sqrt_pcrb_z_m = 0.0;   ///< sqrt(mean PCRB height variance) over the smoothed samples
  double rmse_z_smoothed_m = 0.0;  ///< RMS height error over the smoothed samples
  double sqrt_trace_smoothed_m = 0.0;  ///< sqrt(mean trace P) of the smoothed covariance
  double sqrt_trace_online_m = 0.0;    ///< sqrt(mean trace P) of the online covariance
  /// The noise models against the data: per factor kind (imu, bias_walk, range, prior), the sum of the whitened
  /// squared residuals ||W r(x_true)||^2 at the truth and the sum of the residual dimensions. For a model that
  /// matches the simulated noise their ratio is 1 (below 1: the factor's covariance is larger than the noise).
  std::map<std::string, std::pair<double, double>> truth_chi2;
};

/// Generate the synthetic flight of this seed (synthetic::generateFlight, seed selects shape and IMU noise), draw
/// Gaussian ranges with the same seed (gaussianRangeSource), run the graph estimator through runOfflineWith (the
/// input sequencer, as every offline tool), and measure online and smoothed NEES and the PCRB.
SeedConsistency runConsistencySeed(std::uint64_t seed, const ConsistencyOptions& opt);

/// Position marginals (3x3, world) of nodes 0, stride, 2 stride, ... of the estimator's graph, from the
/// information matrix linearised at truth (the PCRB). truth holds every variable of the graph (range biases included;
/// std::invalid_argument naming the variable otherwise).
std::vector<Mat3> pcrbPositionCovariances(const Estimator& est, const backend::Values& truth, int stride);

/// p-quantile of chi2(k): bisection on its CDF, the regularised incomplete gamma function P(k/2, x/2) (series and
/// continued fraction, Press et al., Numerical Recipes, sec. 6.2); to about 1e-10 relative.
double chiSquareQuantile(double p, double k);

/// Two-sided interval [lo, hi] of the average of `samples` independent NEES values of dimension dof, at the given
/// confidence (e.g. 0.95): chi2 quantiles of samples * dof, divided by samples.
struct Interval {
  double lo = 0.0, hi = 0.0;
};
Interval neesAverageInterval(size_t samples, int dof, double confidence);

}  // namespace pipeline
}  // namespace til
