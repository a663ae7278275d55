/// @file statistics.cpp
/// @brief Timing and TOA range-error statistics.
#include "toa_imu_localization/eval/statistics.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace til {
namespace eval {

double nearestRank(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return NAN;
  const size_t n = sorted.size();
  const size_t rank = size_t(std::ceil(q * double(n)));
  return sorted[std::min(n, std::max<size_t>(rank, 1)) - 1];
}

TimingStats timingStats(std::vector<double> v) {
  TimingStats s;
  s.count = v.size();
  if (v.empty()) return s;
  s.sum_s = std::accumulate(v.begin(), v.end(), 0.0) / 1000.0;
  s.mean_ms = s.sum_s * 1000.0 / double(v.size());
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  s.median_ms = n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  s.p95_ms = nearestRank(v, 0.95);
  s.max_ms = v.back();
  return s;
}

std::vector<ToaStats> toaStats(const std::vector<RangeMeasurement>& ranges, int num_bs) {
  std::vector<ToaStats> out(std::max(0, num_bs));
  std::vector<double> sum(out.size(), 0.0), sum2(out.size(), 0.0);
  for (size_t k = 0; k < out.size(); ++k) out[k].bs_id = int(k) + 1, out[k].max_abs = 0.0;
  for (const auto& r : ranges) {
    if (r.bs_id < 1 || r.bs_id > num_bs) continue;
    ToaStats& s = out[r.bs_id - 1];
    if (!r.detected || !std::isfinite(r.range_m) || !std::isfinite(r.true_range_m)) {
      ++s.missed;
      continue;
    }
    const double e = r.range_m - r.true_range_m;
    ++s.count;
    sum[r.bs_id - 1] += e;
    sum2[r.bs_id - 1] += e * e;
    s.max_abs = std::max(s.max_abs, std::abs(e));
  }
  for (size_t k = 0; k < out.size(); ++k) {
    const double n = double(out[k].count);
    if (n < 1) continue;
    out[k].mean = sum[k] / n;
    // Sample std (n - 1), as MATLAB's std() that the paper's tables presumably used.
    out[k].std = n > 1 ? std::sqrt(std::max(0.0, (sum2[k] - n * out[k].mean * out[k].mean) / (n - 1))) : 0.0;
  }
  return out;
}

}  // namespace eval
}  // namespace til
