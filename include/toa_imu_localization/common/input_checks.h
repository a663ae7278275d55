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

/// Beyond this a stamp is no time of a flight [s]: 317 years from the zero of any clock (Unix time is 1.8e9 s;
/// nanoseconds read as seconds are 1.8e18). At that magnitude a double still resolves 2 us, so that epochs of a
/// kHz grid advance (at 1e300 s, t0 + k / rate is t0 for every k).
constexpr double kMaxStampS = 1e10;
/// A finite stamp within kMaxStampS of zero.
inline bool isFlightTime(double t_s) { return std::abs(t_s) <= kMaxStampS; }

/// Reason an IMU sample must be dropped ("imu_nonfinite", "imu_implausible", "imu_not_increasing"), or nullptr;
/// detail gets the text.
inline const char* imuRejection(const ImuSample& s, const std::optional<ImuSample>& last, std::string* detail) {
  if (!std::isfinite(s.t_s) || !s.gyro_radps.allFinite() || !s.acc_mps2.allFinite()) {
    *detail = "IMU sample with NaN/Inf at t=" + std::to_string(s.t_s);
    return "imu_nonfinite";
  }
  if (!isFlightTime(s.t_s)) {
    *detail = "IMU sample stamped beyond any flight (t=" + std::to_string(s.t_s) + ")";
    return "imu_implausible";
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
  MeasurementTypeSet accepted_types = kRangeTypes;  ///< types the estimator models (EpochGridParams)
};

/// Reason a range must be dropped, or nullptr; on acceptance *epoch gets the epoch / node index of the range.
/// Reasons: range_unknown_bs, range_type_unsupported, range_unknown_ref_bs, range_tdoa_self_reference,
/// range_not_detected, range_nonfinite, range_negative, range_implausible, range_before_imu, range_before_start,
/// range_off_node_grid. The checks depend on the type (types.h, MeasurementType):
///  - toa, rtt: a distance, in [0, max_range_m];
///  - tdoa: a difference of distances, |tdoa| <= max_range_m, against a known reference BS other than bs_id;
///  - pseudorange: distance + c * clock offset, finite (a free-running clock makes it any size, of either sign).
inline const char* rangeRejection(const RangeMeasurement& r, const RangeCheck& c, std::string* detail, double* epoch) {
  const std::string where = std::string(measurementTypeName(r.type)) + " range to BS " + std::to_string(r.bs_id) +
                            (r.type == MeasurementType::kTdoa ? " (reference BS " + std::to_string(r.ref_bs_id) + ")" : "") +
                            " at t=" + std::to_string(r.t_s);
  auto no = [&](const char* reason, const std::string& why) {
    *detail = where + ": " + why;
    return reason;
  };
  if (!c.stations || !c.stations->count(r.bs_id)) return no("range_unknown_bs", "unknown base station id");
  if (!(c.accepted_types & measurementTypeBit(r.type)))
    return no("range_type_unsupported", std::string("the estimator does not model ") + measurementTypeName(r.type) +
                                            " measurements (it accepts: " + measurementTypeNames(c.accepted_types) + ")");
  const bool tdoa = r.type == MeasurementType::kTdoa;
  if (tdoa && !c.stations->count(r.ref_bs_id)) return no("range_unknown_ref_bs", "tdoa whose reference BS is unknown");
  if (tdoa && r.ref_bs_id == r.bs_id) return no("range_tdoa_self_reference", "tdoa against its own station");
  if (!r.detected) return no("range_not_detected", "no detection");
  if (!std::isfinite(r.range_m) || !std::isfinite(r.t_s)) return no("range_nonfinite", "NaN/Inf");
  if (!isFlightTime(r.t_s)) return no("range_implausible", "stamped beyond any flight");
  const bool distance = r.type == MeasurementType::kToa || r.type == MeasurementType::kRtt;
  if (distance && r.range_m < 0.0) return no("range_negative", "negative range");
  if ((distance || tdoa) && std::abs(r.range_m) > c.max_range_m) return no("range_implausible", "beyond max_range_m");
  if (!c.have_imu && !c.initialized) return no("range_before_imu", "before the first IMU sample");
  if (!c.initialized || r.t_s < c.t0_s - c.tolerance_s) return no("range_before_start", "before the estimator's start");
  const double k = std::round((r.t_s - c.t0_s) / c.period_s);
  // A finite stamp can still lie beyond any flight: its epoch index would not fit an integer (1e15 epochs of 1 ms
  // are 30,000 years).
  if (!(k < 1e15)) return no("range_implausible", "stamped beyond any flight (epoch " + std::to_string(k) + ")");
  if (std::abs(r.t_s - (c.t0_s + k * c.period_s)) > c.tolerance_s)
    return no("range_off_node_grid", "not within range_time_tolerance_s of a node / epoch time");
  *epoch = k;
  return nullptr;
}

}  // namespace til
