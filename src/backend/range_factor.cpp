#include "toa_imu_localization/backend/range_factor.h"

#include <cmath>
#include <stdexcept>

#include "toa_imu_localization/common/so3.h"

namespace til {
namespace backend {

namespace {

// Distance from the antenna to L, its unit direction, and d(distance)/d(pose tangent) (1 x 6).
struct Geometry {
  double n = 0.0;
  Vec3 u = Vec3::UnitX();
};
Geometry geometry(const Variable& T, const Vec3& lever, const Vec3& L) {
  const Vec3 d = T.x.head<3>() + T.R * lever - L;
  Geometry g;
  g.n = d.norm();
  // At the singular point (antenna on the BS) any unit direction is a valid subgradient; pick x.
  if (g.n > 1e-12) g.u = d / g.n;
  return g;
}

}  // namespace

RangeFactor::RangeFactor(Key pose, const StationRef& bs, double range_m, double sigma_m, const Vec3& lever,
                         std::optional<Key> bias, std::optional<Key> clock)
    : Factor({pose}, sqrtInformationFromSigmas(VecX::Constant(1, sigma_m))),
      range_m_(range_m),
      lever_arm_body_(lever),
      bs_position_(bs.position) {
  if (!std::isfinite(range_m)) throw std::invalid_argument("RangeFactor: range is not finite");
  if (!bs.key && !bs.position.allFinite()) throw std::invalid_argument("RangeFactor: the station's position is not finite");
  const auto slot = [&](std::optional<Key> k, int* s) {
    if (!k) return;
    *s = int(keys_.size());
    keys_.push_back(*k);
  };
  slot(bs.key, &bs_slot_);
  slot(bias, &bias_slot_);
  slot(clock, &clock_slot_);
}

VecX RangeFactor::evaluate(const Values& x, std::vector<MatX>* J) const {
  const Variable& T = x.at(keys_[0]);
  const Geometry g = geometry(T, lever_arm_body_, bs_slot_ >= 0 ? x.vec3(keys_[bs_slot_]) : bs_position_);
  VecX r(1);
  r[0] = range_m_ - g.n;
  if (bias_slot_ >= 0) r[0] -= x.at(keys_[bias_slot_]).x[0];
  if (clock_slot_ >= 0) r[0] -= x.at(keys_[clock_slot_]).x[0];
  if (J) {
    J->resize(keys_.size());
    MatX& JT = (*J)[0];
    JT.resize(1, 6);
    // p_ant(theta) = p + R Exp(theta) l ~= p + R l - R [l]x theta.
    JT.block<1, 3>(0, 0) = g.u.transpose() * T.R * so3::hat(lever_arm_body_);
    JT.block<1, 3>(0, 3) = -g.u.transpose();
    if (bs_slot_ >= 0) (*J)[bs_slot_] = g.u.transpose();
    if (bias_slot_ >= 0) (*J)[bias_slot_] = MatX::Constant(1, 1, -1.0);
    if (clock_slot_ >= 0) {
      (*J)[clock_slot_] = MatX::Zero(1, 2);
      (*J)[clock_slot_](0, 0) = -1.0;
    }
  }
  return r;
}

TdoaFactor::TdoaFactor(Key pose, const StationRef& bs, const StationRef& ref, double tdoa_m, double sigma_m,
                       const Vec3& lever, std::optional<Key> bias_bs, std::optional<Key> bias_ref)
    : Factor({pose}, sqrtInformationFromSigmas(VecX::Constant(1, sigma_m))),
      tdoa_m_(tdoa_m),
      lever_arm_body_(lever),
      bs_position_(bs.position),
      ref_position_(ref.position) {
  if (!std::isfinite(tdoa_m)) throw std::invalid_argument("TdoaFactor: range difference is not finite");
  if (bs.key && ref.key && *bs.key == *ref.key)
    throw std::invalid_argument("TdoaFactor: the reference station is the station itself");
  if ((!bs.key && !bs.position.allFinite()) || (!ref.key && !ref.position.allFinite()))
    throw std::invalid_argument("TdoaFactor: a station's position is not finite");
  if (bool(bias_bs) != bool(bias_ref)) throw std::invalid_argument("TdoaFactor: give both range biases or neither");
  if (bs.key) {
    bs_slot_ = int(keys_.size());
    keys_.push_back(*bs.key);
  }
  if (ref.key) {
    ref_slot_ = int(keys_.size());
    keys_.push_back(*ref.key);
  }
  if (bias_bs) {
    bias_slot_ = int(keys_.size());
    keys_.push_back(*bias_bs);
    keys_.push_back(*bias_ref);
  }
}

VecX TdoaFactor::evaluate(const Values& x, std::vector<MatX>* J) const {
  const Variable& T = x.at(keys_[0]);
  const Geometry gb = geometry(T, lever_arm_body_, bs_slot_ >= 0 ? x.vec3(keys_[bs_slot_]) : bs_position_);
  const Geometry gr = geometry(T, lever_arm_body_, ref_slot_ >= 0 ? x.vec3(keys_[ref_slot_]) : ref_position_);
  VecX r(1);
  r[0] = tdoa_m_ - (gb.n - gr.n);
  if (bias_slot_ >= 0) r[0] -= x.at(keys_[bias_slot_]).x[0] - x.at(keys_[bias_slot_ + 1]).x[0];
  if (J) {
    J->resize(keys_.size());
    const Vec3 du = gb.u - gr.u;  // d(d_bs - d_ref)/d(p_ant)
    MatX& JT = (*J)[0];
    JT.resize(1, 6);
    JT.block<1, 3>(0, 0) = du.transpose() * T.R * so3::hat(lever_arm_body_);
    JT.block<1, 3>(0, 3) = -du.transpose();
    if (bs_slot_ >= 0) (*J)[bs_slot_] = gb.u.transpose();
    if (ref_slot_ >= 0) (*J)[ref_slot_] = -gr.u.transpose();
    if (bias_slot_ >= 0) {
      (*J)[bias_slot_] = MatX::Constant(1, 1, -1.0);
      (*J)[bias_slot_ + 1] = MatX::Constant(1, 1, 1.0);
    }
  }
  return r;
}

}  // namespace backend
}  // namespace til
