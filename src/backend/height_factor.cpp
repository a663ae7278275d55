#include "toa_imu_localization/backend/height_factor.h"

#include <cmath>
#include <stdexcept>

#include "toa_imu_localization/common/so3.h"

namespace til {
namespace backend {

HeightFactor::HeightFactor(Key pose, Key floor, double range_m, double sigma_m)
    : Factor({pose, floor}, sqrtInformationFromSigmas(VecX::Constant(1, sigma_m))), range_m_(range_m) {
  if (!std::isfinite(range_m)) throw std::invalid_argument("HeightFactor: range is not finite");
}

VecX HeightFactor::evaluate(const Values& x, std::vector<MatX>* J) const {
  const Variable& T = x.at(keys_[0]);
  const double f = x.at(keys_[1]).x[0];
  const Vec3 e3 = Vec3::UnitZ();
  // cos(tilt), floored at cos(60 deg): beyond it the model (and the ray) no longer holds.
  const double c = std::max(0.5, (T.R * e3).z());
  const double h = T.x[2] - f;
  VecX r(1);
  r[0] = range_m_ - h / c;
  if (J) {
    J->resize(2);
    MatX& JT = (*J)[0];
    JT.setZero(1, 6);
    // R -> R Exp(theta): (R e3)_z -> c - e3^T R [e3]x theta; d(h / c)/d theta = h / c^2 e3^T R [e3]x.
    if ((T.R * e3).z() > 0.5) JT.block<1, 3>(0, 0) = -(h / (c * c)) * (e3.transpose() * T.R * so3::hat(e3));
    JT(0, 5) = -1.0 / c;
    (*J)[1] = MatX::Constant(1, 1, 1.0 / c);
  }
  return r;
}

}  // namespace backend
}  // namespace til
