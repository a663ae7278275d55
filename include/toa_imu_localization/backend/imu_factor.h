/// @file imu_factor.h
/// @brief IMU preintegration factor between nodes i and j.
///
/// Keys (X_i, V_i, B_i, X_j, V_j). Residual (Forster et al., T-RO 2017, eq. (45)), with first-order bias correction
/// around the preintegration's linearisation bias (eq. (44)):
///   r_R = Log( (dR Exp(J_R^g db_g))^T R_i^T R_j )
///   r_v = R_i^T (v_j - v_i - g dT) - (dv + J_v^g db_g + J_v^a db_a)
///   r_p = R_i^T (p_j - p_i - v_i dT - 1/2 g dT^2) - (dp + J_p^g db_g + J_p^a db_a)
/// Covariance: the preintegrated 9x9 covariance. Jacobians: Forster Appendix C, in this project's tangent
/// conventions (values.h: rotation perturbed on the right, position and velocity in the world frame).
#pragma once

#include "toa_imu_localization/backend/factor.h"
#include "toa_imu_localization/backend/preintegration.h"

namespace til {
namespace backend {

class ImuFactor : public Factor {
 public:
  ImuFactor(Key pose_i, Key vel_i, Key bias_i, Key pose_j, Key vel_j, const Preintegration& pim);
  VecX evaluate(const Values& x, std::vector<MatX>* J) const override;
  const Preintegration& preintegration() const { return pim_; }

 private:
  Preintegration pim_;
};

/// Bias random walk between consecutive nodes: r = b_j - b_i, Sigma = diag(s_gw^2 dT I3, s_aw^2 dT I3).
class BiasRandomWalkFactor : public Factor {
 public:
  BiasRandomWalkFactor(Key bias_i, Key bias_j, double gyro_random_walk, double acc_random_walk, double dt_s);
  VecX evaluate(const Values& x, std::vector<MatX>* J) const override;
};

}  // namespace backend
}  // namespace til
