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
/// A preintegrated covariance that is not positive definite (e.g. an interval with no IMU time in it) is repaired
/// here (repairedCovariance, floor kMinImuVariance) and flagged, never thrown from the solver.
#pragma once

#include "toa_imu_localization/backend/factor.h"
#include "toa_imu_localization/backend/preintegration.h"

namespace til {
namespace backend {

/// Smallest variance an IMU factor's covariance is raised to when it must be repaired (std 1e-9 in rad, m/s, m):
/// far below any sensor's noise over one node interval, large enough to keep the information finite.
constexpr double kMinImuVariance = 1e-18;
/// Shortest interval a bias random-walk factor is built for [s].
constexpr double kMinBiasWalkDt = 1e-6;

class ImuFactor : public Factor {
 public:
  ImuFactor(Key pose_i, Key vel_i, Key bias_i, Key pose_j, Key vel_j, const Preintegration& pim);
  VecX evaluate(const Values& x, std::vector<MatX>* J) const override;
  const Preintegration& preintegration() const { return pim_; }
  /// True if the preintegrated covariance was not positive definite and had to be repaired.
  bool covarianceRepaired() const { return repaired_; }

 private:
  Preintegration pim_;
  bool repaired_ = false;
};

/// Bias random walk between consecutive nodes: r = b_j - b_i, Sigma = diag(s_gw^2 dT I3, s_aw^2 dT I3), with dT
/// floored at kMinBiasWalkDt (a zero-length interval would give an infinite information).
class BiasRandomWalkFactor : public Factor {
 public:
  BiasRandomWalkFactor(Key bias_i, Key bias_j, double gyro_random_walk, double acc_random_walk, double dt_s);
  VecX evaluate(const Values& x, std::vector<MatX>* J) const override;
};

}  // namespace backend
}  // namespace til
