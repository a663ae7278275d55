/// @file preintegration.h
/// @brief On-manifold IMU preintegration between two graph nodes.
///
/// Model (Forster, Carlone, Dellaert, Scaramuzza, "On-Manifold Preintegration for Real-Time Visual-Inertial
/// Odometry", T-RO 2017, Sec. V-VI): with bias-corrected samples w = w_m - b_g, a = a_m - b_a held constant over
/// each sample interval dt,
///   dR <- dR Exp(w dt)
///   dv <- dv + dR Jl(w dt) a dt                   (exact for a constant rate inside the interval)
///   dp <- dp + dv dt + dR Gamma2(w dt) a dt^2     (Gamma2 = int_0^1 (1-s) Exp(s phi) ds, see so3.h)
/// Forster's eqs. (26)-(28) are the first-order (Jl = I, Gamma2 = I/2) form of the same recursion; the exact
/// in-interval integral makes a constant-rate, constant-acceleration scenario exact at any dt.
/// The 9x9 covariance of [dphi, dv, dp] (dphi: right perturbation of dR) is propagated per sample,
/// Sigma <- A Sigma A^T + B_g (s_g^2/dt) B_g^T + B_a (s_a^2/dt) B_a^T (Forster eq. (63), with the discrete
/// white-noise covariance density^2 / dt), plus integration_sigma^2 dt on the position block (as GTSAM's
/// integrationCovariance). Bias Jacobians d(dR, dv, dp)/d(b_g, b_a) follow Forster Appendix B, extended with
/// the in-interval terms of the exact recursion; they serve the first-order bias correction (Forster eq. (44)).
#pragma once

#include <string>
#include <vector>

#include "toa_imu_localization/common/types.h"

namespace til {
namespace backend {

/// IMU noise model: the sensor's densities (ImuNoiseDensities) plus the integration uncertainty and gravity.
struct ImuNoiseParams : ImuNoiseDensities {
  double integration_sigma = 1e-4;        ///< integration uncertainty density [m/s/sqrt(Hz)] (0 allowed)
  Vec3 gravity_world = Vec3(0.0, 0.0, -kGravity);  ///< [m/s^2]
  /// Every problem found (empty when valid).
  std::vector<std::string> validate() const;
};

class Preintegration {
 public:
  /// @param bias_lin the bias [b_g; b_a] the samples are corrected with (the linearisation bias).
  explicit Preintegration(const ImuNoiseParams& noise, const Vec6& bias_lin = Vec6::Zero());

  /// Integrate one sample held over dt seconds. Returns false (and changes nothing) if dt <= 0 or any input
  /// is not finite.
  bool integrate(const Vec3& gyro_radps, const Vec3& acc_mps2, double dt_s);
  /// The same with other noise densities for this sample: an IMU gap bridged by holding the last sample uses the
  /// densities of the motion that may have happened meanwhile, so that the covariance grows with the gap.
  bool integrate(const Vec3& gyro_radps, const Vec3& acc_mps2, double dt_s, double gyro_noise_density,
                 double acc_noise_density);
  /// Start over (same noise and bias).
  void reset(const Vec6& bias_lin);

  double deltaT() const { return dt_sum_; }
  const Mat3& deltaR() const { return dR_; }
  const Vec3& deltaV() const { return dv_; }
  const Vec3& deltaP() const { return dp_; }
  /// Covariance of [dphi, dv, dp].
  const Mat9& covariance() const { return cov_; }
  const Vec6& biasLin() const { return bias_lin_; }
  const ImuNoiseParams& noise() const { return noise_; }
  size_t numSamples() const { return n_; }

  const Mat3& dR_dbg() const { return dR_dbg_; }
  const Mat3& dV_dbg() const { return dV_dbg_; }
  const Mat3& dV_dba() const { return dV_dba_; }
  const Mat3& dP_dbg() const { return dP_dbg_; }
  const Mat3& dP_dba() const { return dP_dba_; }

  /// First-order bias-corrected increments for bias b = [b_g; b_a] (Forster eq. (44)).
  Mat3 correctedDeltaR(const Vec6& b) const;
  Vec3 correctedDeltaV(const Vec6& b) const;
  Vec3 correctedDeltaP(const Vec6& b) const;

  /// Propagate the state of node i to node j (Forster eq. (33) with the corrected increments).
  void predict(const Pose3& T_i, const Vec3& v_i, const Vec6& b, Pose3* T_j, Vec3* v_j) const;

 private:
  ImuNoiseParams noise_;
  Vec6 bias_lin_;
  double dt_sum_ = 0.0;
  size_t n_ = 0;
  Mat3 dR_ = Mat3::Identity();
  Vec3 dv_ = Vec3::Zero(), dp_ = Vec3::Zero();
  Mat9 cov_ = Mat9::Zero();
  Mat3 dR_dbg_ = Mat3::Zero(), dV_dbg_ = Mat3::Zero(), dV_dba_ = Mat3::Zero(), dP_dbg_ = Mat3::Zero(),
       dP_dba_ = Mat3::Zero();
};

}  // namespace backend
}  // namespace til
