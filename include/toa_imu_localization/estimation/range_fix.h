/// @file range_fix.h
/// @brief A position from a set of ranges taken at one place (a vehicle at rest, or a short window in flight):
///        TOA / RTT ranges and TDOA range differences mixed, solved by iteratively reweighted Gauss-Newton with a
///        Cauchy weight (Holland and Welsch, "Robust regression using iteratively reweighted least-squares", 1977;
///        the Cauchy weight w(z) = 1 / (1 + (z / c)^2)), from several starting points, keeping the lowest robust
///        cost. The self-initialisation of init_mode auto (input/input_sequencer.h) uses it; no ground truth.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "toa_imu_localization/common/types.h"

namespace til {
namespace baseline {

struct RangeFixParams {
  double cauchy_c = 2.3849;    ///< Cauchy scale in sigmas (95 % efficiency at the Gaussian)
  int max_iterations = 50;
  double tol_m = 1e-5;         ///< stop when the step is below this [m]
  double max_step_m = 2.0;     ///< clamp of one step [m]
  double inlier_sigmas = 3.0;  ///< a measurement within this many sigmas of the fix is an inlier
  int min_stations = 4;        ///< distinct stations the measurements must involve
  /// A solution further than this outside the stations' bounding box is discarded: the stations of an indoor
  /// deployment surround the volume they serve, and a TDOA cost has branches far outside it (a tag near the
  /// plane of the low stations fits a point metres above the room almost as well) [m]. Negative: no bound.
  double box_margin_m = 1.0;
  /// The fix must explain its measurements: the robust scale 1.4826 median(|e| / sigma) at most this (else the
  /// measurements disagree, e.g. multipath on the floor).
  double max_robust_scale = 2.0;
};

struct RangeFix {
  bool ok = false;
  std::string problem;          ///< why ok is false
  Vec3 p = Vec3::Zero();        ///< the antenna position [m]
  Mat3 covariance = Mat3::Zero();  ///< (J^T W J)^-1 at the solution, W the robust weights over sigma^2
  size_t used = 0;              ///< measurements of a supported type to known stations
  size_t inliers = 0;           ///< of those, within inlier_sigmas of the fix
  double rms_inlier_m = 0.0;    ///< RMS residual of the inliers [m]
  double robust_scale = 0.0;    ///< 1.4826 median(|e| / sigma) at the fix (1 for measurements as noisy as their sigma)
  /// Per station: (measurements involving it, of those beyond inlier_sigmas). A TDOA counts for both stations.
  std::map<int, std::pair<size_t, size_t>> per_station;
};

/// Fault exclusion (the receiver-autonomous integrity monitoring idea: Parkinson and Axelrad, "Autonomous GPS
/// integrity monitoring using the pseudorange residual", Navigation 35(2), 1988): when more than
/// max_outlier_share of the fix's measurements are outliers, each station is left out in turn; a station whose
/// removal leaves at most a third of that share of outliers (and under max_outlier_share) is the faulty one.
/// Returns its id (0: none found) and, in *without, the fix without it.
int findFaultyStation(const std::vector<RangeMeasurement>& ranges, const std::map<int, Vec3>& bs, const RangeFix& fix,
                      RangeFix* without, const RangeFixParams& p = {}, double max_outlier_share = 0.1);

/// Measured minus predicted for one measurement at the antenna position p: the range (kToa, kRtt) or the range
/// difference |p - station| - |p - reference station| (kTdoa). NaN for other types, unknown stations or no value.
double rangeResidual(const RangeMeasurement& r, const std::map<int, Vec3>& bs, const Vec3& p);

/// The antenna position that best explains ranges (kToa, kRtt, kTdoa; others are ignored) to the stations of bs.
/// ok is false when fewer than min_stations distinct stations are involved, when no solution lies within the
/// stations' box (box_margin_m), when the normal matrix is singular, when fewer than half of the measurements are
/// inliers of the best solution, or when its robust scale exceeds max_robust_scale. The covariance is scaled by
/// max(1, robust_scale^2).
RangeFix fixPosition(const std::vector<RangeMeasurement>& ranges, const std::map<int, Vec3>& bs,
                     const RangeFixParams& p = {});

}  // namespace baseline
}  // namespace til
