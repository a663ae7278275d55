/// @file statistics.h
/// @brief Summary statistics of a run that the evaluation reports beside the trajectory errors (no ROS): the
///        per-update solver times and the TOA range errors per base station.
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

#include "toa_imu_localization/common/types.h"

namespace til {
namespace eval {

/// The nearest-rank q-quantile of sorted values (0 < q <= 1): the ceil(q n)-th smallest; NaN without values.
double nearestRank(const std::vector<double>& sorted, double q);

/// Per-update solver times. Without updates count is 0 and every other field NaN.
struct TimingStats {
  size_t count = 0;
  double sum_s = NAN;      ///< total [s]
  double mean_ms = NAN;
  double median_ms = NAN;  ///< of an even count: the mean of the two middle values
  double p95_ms = NAN;     ///< nearest rank: the ceil(0.95 n)-th smallest
  double max_ms = NAN;
};
TimingStats timingStats(std::vector<double> update_ms);

/// The error (measured - true range) of one base station's ranges.
struct ToaStats {
  int bs_id = 0;
  size_t count = 0;   ///< detected, finite ranges
  size_t missed = 0;  ///< not detected or non-finite
  double mean = NAN, std = NAN, max_abs = NAN;  ///< [m]; std is the sample std (n - 1)
};
/// One entry per BS1..BS<num_bs> (in that order); ranges of other ids are ignored.
std::vector<ToaStats> toaStats(const std::vector<RangeMeasurement>& ranges, int num_bs);

}  // namespace eval
}  // namespace til
