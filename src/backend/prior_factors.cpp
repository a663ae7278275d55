#include "toa_imu_localization/backend/prior_factors.h"

#include <stdexcept>

#include "toa_imu_localization/common/so3.h"

namespace til {
namespace backend {

PriorFactor::PriorFactor(Key key, const Variable& prior, const VecX& sigmas)
    : Factor({key}, sqrtInformationFromSigmas(sigmas)), prior_(prior) {
  if (sigmas.size() != prior.dim()) throw std::invalid_argument("PriorFactor: one sigma per tangent component needed");
}

PriorFactor::PriorFactor(Key key, const Variable& prior, const MatX& cov, bool)
    : Factor({key}, sqrtInformationFromCovariance(cov)), prior_(prior) {
  if (cov.rows() != prior.dim()) throw std::invalid_argument("PriorFactor: covariance size differs from the tangent");
}

VecX PriorFactor::evaluate(const Values& x, std::vector<MatX>* J) const {
  const Variable& v = x.at(keys_[0]);
  const VecX r = prior_.localCoordinates(v);
  if (J) {
    J->resize(1);
    MatX& Jk = (*J)[0];
    Jk = MatX::Identity(v.dim(), v.dim());
    if (v.kind == VarKind::kPose) Jk.block<3, 3>(0, 0) = so3::rightJacobianInverse(r.head<3>());
  }
  return r;
}

}  // namespace backend
}  // namespace til
