#include "toa_imu_localization/backend/range_factor.h"

#include <cmath>
#include <stdexcept>

#include "toa_imu_localization/common/so3.h"

namespace til {
namespace backend {

RangeFactor::RangeFactor(Key pose, Key bs, double range_m, double sigma_m, const Vec3& lever)
    : Factor({pose, bs}, sqrtInformationFromSigmas(VecX::Constant(1, sigma_m))), range_m_(range_m), lever_arm_body_(lever) {
  if (!std::isfinite(range_m)) throw std::invalid_argument("RangeFactor: range is not finite");
}

VecX RangeFactor::evaluate(const Values& x, std::vector<MatX>* J) const {
  const Variable& T = x.at(keys_[0]);
  const Vec3 L = x.vec3(keys_[1]);
  const Vec3 p_ant = T.x.head<3>() + T.R * lever_arm_body_;
  const Vec3 d = p_ant - L;
  const double n = d.norm();
  VecX r(1);
  r[0] = range_m_ - n;
  if (J) {
    J->resize(2);
    // At the singular point (antenna on the BS) any unit direction is a valid subgradient; pick x.
    const Vec3 u = n > 1e-12 ? Vec3(d / n) : Vec3::UnitX();
    MatX& JT = (*J)[0];
    JT.resize(1, 6);
    // p_ant(theta) = p + R Exp(theta) l ~= p + R l - R [l]x theta.
    JT.block<1, 3>(0, 0) = u.transpose() * T.R * so3::hat(lever_arm_body_);
    JT.block<1, 3>(0, 3) = -u.transpose();
    (*J)[1] = u.transpose();
  }
  return r;
}

}  // namespace backend
}  // namespace til
