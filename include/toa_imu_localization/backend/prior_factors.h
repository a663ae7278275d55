/// @file prior_factors.h
/// @brief Priors on a single variable: r = local(prior, x) in the variable's tangent (values.h).
///
/// Pose: r = [Log(R_0^T R); p - p_0], J = blockdiag(Jr^-1(r_R), I) (Sola et al. 2018, eq. (144)).
/// Vec3 / Bias: r = x - x_0, J = I. Covariance given per tangent component.
///
/// MarginalFactor: what is left of eliminated variables, as a linear Gaussian factor on the variables they were
/// connected to (their separator), for a fixed-lag smoother. r = A s + b with s the stacked local(x_0, x) of its
/// keys from the linearisation points x_0 of the marginalisation, and A, b fixed there (the linear container
/// factor of GTSAM's fixed-lag smoothers, Dellaert and Kaess 2017, ch. 5; the Jacobian is kept as it was,
/// first-estimates style, so the information it adds never changes).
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

/// The marginal 1/2 ds^T H ds - g^T ds of a Schur complement H (symmetric positive semi-definite) and g, on keys
/// at the linearisation points x0 (in key order, blocks of their tangent dimensions).
class MarginalFactor : public Factor {
 public:
  /// A^T A = H and -A^T b = g (on H's range): A = L^T, b = -L^-1 g from the Cholesky factor H = L L^T when its
  /// pivots are above relative_floor x the largest; otherwise A = Lambda^1/2 V^T, b = -Lambda^-1/2 V^T g from
  /// H = V Lambda V^T over the eigenvalues above relative_floor x the largest (the rest: directions H says nothing
  /// about).
  /// residualDim() is that rank (0 when H is zero: the factor then says nothing).
  MarginalFactor(std::vector<Key> keys, std::vector<Variable> x0, const MatX& H, const VecX& g,
                 double relative_floor = 1e-12);
  VecX evaluate(const Values& x, std::vector<MatX>* J) const override;
  const MatX& jacobian() const { return A_; }
  const VecX& offset() const { return b_; }

 private:
  std::vector<Variable> x0_;
  MatX A_;
  VecX b_;
};

}  // namespace backend
}  // namespace til
