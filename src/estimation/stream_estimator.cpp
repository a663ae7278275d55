#include "toa_imu_localization/estimation/stream_estimator.h"

#include <cmath>

namespace til {

std::vector<std::string> EpochGridParams::validate(const std::string& rate_key, const std::string& period) const {
  std::vector<std::string> p;
  auto positive = [&](double v, const std::string& name) {
    if (!(v > 0.0) || !std::isfinite(v)) p.push_back(name + " must be positive and finite");
  };
  positive(rate_hz, rate_key);
  positive(range_time_tolerance_s, "range_time_tolerance_s");
  positive(range_sigma_floor_m, "range_sigma_floor_m");
  positive(max_range_m, "max_range_m");
  positive(max_imu_gap_s, "max_imu_gap_s");
  if (base_stations.empty()) p.push_back("base_stations must not be empty");
  std::map<int, int> seen;
  for (const auto& bs : base_stations) {
    if (++seen[bs.id] > 1) p.push_back("base station id " + std::to_string(bs.id) + " appears twice");
    if (!bs.p_in_world.allFinite()) p.push_back("base station " + std::to_string(bs.id) + " position is not finite");
  }
  if (range_time_tolerance_s >= 0.5 / rate_hz)
    p.push_back("range_time_tolerance_s must be below half the " + period + " period");
  return p;
}

}  // namespace til
