/// @file input_checks.h
/// @brief The input checks every estimator applies (graph, filters): one definition of what an acceptable IMU
///        sample and range are, and of the reason names reported in rejected_inputs.
#pragma once

#include <cmath>
#include <map>
#include <optional>
#include <string>

#include "toa_imu_localization/common/types.h"

namespace til {

/// Beyond these an IMU sample is not a measurement: 100 rad/s is 16 turns per second and 1000 m/s^2 is 100 g, many
/// times the full scale of any IMU a drone carries (the ADIS16448 of EuRoC: 17 rad/s, 18 g).
constexpr double kMaxPlausibleGyroRadps = 100.0;
constexpr double kMaxPlausibleAccMps2 = 1000.0;

/// Reason an IMU sample must be dropped ("imu_nonfinite", "imu_implausible", "imu_not_increasing"), or nullptr;
/// detail gets the text.
inline const char* imuRejection(const ImuSample& s, const std::optional<ImuSample>& last, std::string* detail) {
  if (!std::isfinite(s.t_s) || !s.gyro_radps.allFinite() || !s.acc_mps2.allFinite()) {
    *detail = "IMU sample with NaN/Inf at t=" + std::to_string(s.t_s);
    return "imu_nonfinite";
  }
  if (s.gyro_radps.lpNorm<Eigen::Infinity>() > kMaxPlausibleGyroRadps ||
      s.acc_mps2.lpNorm<Eigen::Infinity>() > kMaxPlausibleAccMps2) {
    *detail = "IMU sample beyond 100 rad/s or 1000 m/s^2 at t=" + std::to_string(s.t_s);
    return "imu_implausible";
  }
  if (last && s.t_s <= last->t_s) {
    *detail = "IMU stamp " + std::to_string(s.t_s) + " <= previous " + std::to_string(last->t_s);
    return "imu_not_increasing";
  }
  return nullptr;
}

/// What a range is checked against.
struct RangeCheck {
  const std::map<int, Vec3>* stations = nullptr;  ///< known base stations by id
  double max_range_m = 1000.0;                    ///< implausibly far beyond this [m]
  double tolerance_s = 0.0026;                    ///< max distance from an epoch / node time [s]
  double period_s = 0.1;                          ///< epoch / node period [s]
  bool have_imu = false;                          ///< an IMU sample has been received
  bool initialized = false;                       ///< the estimator has started (at t0_s)
  double t0_s = 0.0;
};

/// Reason a range must be dropped, or nullptr; on acceptance *epoch gets the epoch / node index of the range.
/// Reasons: range_unknown_bs, range_not_detected, range_nonfinite, range_negative, range_implausible,
/// range_before_imu, range_before_start, range_off_node_grid, range_tdoa_unsupported.
inline const char* rangeRejection(const RangeMeasurement& r, const RangeCheck& c, std::string* detail, double* epoch) {
  const std::string where = "range to BS " + std::to_string(r.bs_id) + " at t=" + std::to_string(r.t_s);
  auto no = [&](const char* reason, const char* why) {
    *detail = where + ": " + why;
    return reason;
  };
  // No estimator has a TDOA measurement model yet (the graph's range factor and the filters' updates all model
  // d_bs): a range difference would be used as a range. Refused here, the one input check of every estimator,
  // until a TDOA factor exists.
  if (r.type == MeasurementType::kTdoa)
    return no("range_tdoa_unsupported", "TDOA measurement (no estimator models range differences yet)");
  if (!c.stations || !c.stations->count(r.bs_id)) return no("range_unknown_bs", "unknown base station id");
  if (!r.detected) return no("range_not_detected", "no detection");
  if (!std::isfinite(r.range_m) || !std::isfinite(r.t_s)) return no("range_nonfinite", "NaN/Inf");
  if (r.range_m < 0.0) return no("range_negative", "negative range");
  if (r.range_m > c.max_range_m) return no("range_implausible", "beyond max_range_m");
  if (!c.have_imu && !c.initialized) return no("range_before_imu", "before the first IMU sample");
  if (!c.initialized || r.t_s < c.t0_s - c.tolerance_s) return no("range_before_start", "before the estimator's start");
  const double k = std::round((r.t_s - c.t0_s) / c.period_s);
  if (std::abs(r.t_s - (c.t0_s + k * c.period_s)) > c.tolerance_s)
    return no("range_off_node_grid", "not within range_time_tolerance_s of a node / epoch time");
  *epoch = k;
  return nullptr;
}

}  // namespace til
