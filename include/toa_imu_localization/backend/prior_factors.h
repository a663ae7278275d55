/// @file prior_factors.h
/// @brief Priors on a single variable: r = local(prior, x) in the variable's tangent (values.h).
///
/// Pose: r = [Log(R_0^T R); p - p_0], J = blockdiag(Jr^-1(r_R), I) (Sola et al. 2018, eq. (144)).
/// Vec3 / Bias: r = x - x_0, J = I. Covariance given per tangent component.
#pragma once

#include "toa_imu_localization/backend/factor.h"

namespace til {
namespace backend {

class PriorFactor : public Factor {
 public:
  /// @param sigmas one per tangent component of the variable (6 for pose and bias, 3 for Vec3).
  PriorFactor(Key key, const Variable& prior, const VecX& sigmas);
  /// Full covariance in the tangent.
  PriorFactor(Key key, const Variable& prior, const MatX& covariance, bool /*tag: covariance*/);
  VecX evaluate(const Values& x, std::vector<MatX>* J) const override;
  const Variable& prior() const { return prior_; }

 private:
  Variable prior_;
};

}  // namespace backend
}  // namespace til
