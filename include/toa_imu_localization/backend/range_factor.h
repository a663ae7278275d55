/// @file range_factor.h
/// @brief Range-type factors between a pose and base station positions: TOA / RTT ranges and pseudoranges
///        (RangeFactor), and range differences (TdoaFactor). What each measurement type measures: common/types.h.
///
/// With d_i = || p + R l_body - L_i || (l_body the body-to-antenna lever arm in the body frame, L_i the base station
/// position in the world frame):
///  - RangeFactor:  r = rho - (d_bs + beta_bs + c dt), where the range bias beta_bs (a Scalar variable) and the
///    receiver clock offset c dt (the first component of a Clock variable) are optional keys. Without either it is
///    the paper's TOA factor (Kabiri et al. 2023, eq. (10)) with l_body = 0; compare GTSAM's RangeFactor
///    (gtsam/sam/RangeFactor.h). With the clock it is the GNSS pseudorange model (e.g. Groves, "Principles of GNSS,
///    Inertial, and Multisensor Integrated Navigation Systems", 2nd ed., eq. (8.48), the receiver clock term).
///  - TdoaFactor:   r = tdoa - (d_bs - d_ref + beta_bs - beta_ref), the receiver clock cancels (DL-TDOA / RSTD);
///    the two range biases are optional (both or neither).
/// Sigma = sigma_m^2 in both. A base station is either a position variable (its key, e.g. to calibrate it) or a
/// constant: a surveyed position held fixed, which keeps it out of every frontal matrix of the smoother.
#pragma once

#include <optional>

#include "toa_imu_localization/backend/factor.h"

namespace til {
namespace backend {

/// A base station in a range factor: a position variable, or a constant position.
struct StationRef {
  std::optional<Key> key;          ///< the position variable's key; empty: the constant below
  Vec3 position = Vec3::Zero();    ///< world frame [m], used when key is empty
  static StationRef variable(Key k) {
    StationRef s;
    s.key = k;
    return s;
  }
  static StationRef fixed(const Vec3& p) {
    StationRef s;
    s.position = p;
    return s;
  }
};

class RangeFactor : public Factor {
 public:
  RangeFactor(Key pose, const StationRef& base_station, double range_m, double sigma_m,
              const Vec3& lever_arm_body = Vec3::Zero(), std::optional<Key> range_bias = std::nullopt,
              std::optional<Key> clock = std::nullopt);
  RangeFactor(Key pose, Key base_station, double range_m, double sigma_m, const Vec3& lever_arm_body = Vec3::Zero(),
              std::optional<Key> range_bias = std::nullopt, std::optional<Key> clock = std::nullopt)
      : RangeFactor(pose, StationRef::variable(base_station), range_m, sigma_m, lever_arm_body, range_bias, clock) {}
  VecX evaluate(const Values& x, std::vector<MatX>* J) const override;
  /// r = measured - predicted: a late (NLOS) range makes r positive.
  double lateMeasurementSign() const override { return 1.0; }
  double range() const { return range_m_; }
  bool hasBias() const { return bias_slot_ >= 0; }
  bool hasClock() const { return clock_slot_ >= 0; }

 private:
  double range_m_;
  Vec3 lever_arm_body_;
  Vec3 bs_position_;  // the constant station (bs_slot_ < 0)
  int bs_slot_ = -1, bias_slot_ = -1, clock_slot_ = -1;  // index in keys() (-1: absent)
};

class TdoaFactor : public Factor {
 public:
  /// tdoa_m = d(base_station) - d(reference) (types.h, MeasurementType::kTdoa).
  TdoaFactor(Key pose, const StationRef& base_station, const StationRef& reference, double tdoa_m, double sigma_m,
             const Vec3& lever_arm_body = Vec3::Zero(), std::optional<Key> bias_bs = std::nullopt,
             std::optional<Key> bias_ref = std::nullopt);
  TdoaFactor(Key pose, Key base_station, Key reference, double tdoa_m, double sigma_m,
             const Vec3& lever_arm_body = Vec3::Zero(), std::optional<Key> bias_bs = std::nullopt,
             std::optional<Key> bias_ref = std::nullopt)
      : TdoaFactor(pose, StationRef::variable(base_station), StationRef::variable(reference), tdoa_m, sigma_m,
                   lever_arm_body, bias_bs, bias_ref) {}
  VecX evaluate(const Values& x, std::vector<MatX>* J) const override;
  double tdoa() const { return tdoa_m_; }

 private:
  double tdoa_m_;
  Vec3 lever_arm_body_;
  Vec3 bs_position_, ref_position_;  // the constant stations (slot < 0)
  int bs_slot_ = -1, ref_slot_ = -1, bias_slot_ = -1;  // index in keys() (-1: absent); the two biases are adjacent
};

}  // namespace backend
}  // namespace til
