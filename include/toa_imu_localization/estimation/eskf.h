/// @file eskf.h
/// @brief Error-state Kalman filter: IMU strapdown propagation of the nominal state, range updates, bias states.
///
/// Follows J. Sola, "Quaternion kinematics for the error-state Kalman filter", arXiv 1711.02508 (2017):
///  - nominal state x = (p, v, R, a_b, w_b), error state dx = (dp, dv, dtheta, da_b, dw_b) in R^15, dtheta a local
///    (body-frame) rotation error, R_true = R Exp(dtheta);
///  - nominal kinematics per IMU sample (Sec. 5.4.1, eq. 260): p += v dt + 1/2 (R (a_m - a_b) + g) dt^2,
///    v += (R (a_m - a_b) + g) dt, R <- R Exp((w_m - w_b) dt);
///  - error-state transition Fx (eq. 270) and perturbation impulses Q_i (eqs. 262-265): V_i = s_an^2 dt^2 I,
///    Theta_i = s_wn^2 dt^2 I, A_i = s_aw^2 dt I, Omega_i = s_ww^2 dt I, with the discrete white-noise std
///    s_an = acc_noise_density / sqrt(dt) (so s_an^2 dt^2 = density^2 dt), likewise for the gyro;
///  - update (Sec. 6.1, eqs. 273-276): scalar range h = ||p + R lever - b||, Joseph-form covariance update;
///  - injection (eq. 282) and reset with G = I - [1/2 dtheta]x on the attitude block (eqs. 285-287).
/// Ranges of one epoch are applied one by one (sequential scalar updates, relinearised after each).
#pragma once

#include "toa_imu_localization/estimation/epoch_filter.h"

namespace til {
namespace baseline {

struct EskfParams {
  EpochInputParams input;
  // Process noise = sensor densities (input.imu) times these factors (tuned, docs/baselines.md).
  double acc_noise_scale = 50.0;  // tuned (docs/baselines.md)
  double gyro_noise_scale = 1.0;
  double acc_rw_scale = 1.0;
  double gyro_rw_scale = 1.0;
  double range_sigma_scale = 1.0;   ///< measurement sigma = sigma of the range x this (tuned)
  double gate_chi2 = 0.0;           ///< reject a range whose normalised innovation^2 exceeds this (0: no gate)
  // Initial standard deviations (the graph's priors by default).
  double init_pos_sigma_m = 0.01, init_vel_sigma_mps = 0.01, init_rot_sigma_rad = 0.01;
  double init_bias_gyro_sigma = 0.1, init_bias_acc_sigma = 0.1;
  Vec3 lever_arm_body_m = Vec3::Zero();
  std::vector<std::string> validate() const;
  ParamTable table();
};

class Eskf : public EpochFilterBase {
 public:
  using Mat15 = Eigen::Matrix<double, 15, 15>;
  explicit Eskf(const EskfParams& p);
  std::string name() const override { return "eskf"; }
  std::map<std::string, double> diagnostics() const override;
  const Mat15& covariance() const { return P_; }
  NavState state() const;
  /// Blocks of the error-state covariance (error state dp, dv, dtheta_body, dba, dbg): pose as 6x6 in
  /// [dtheta_body, dp_world], velocity 3x3.
  MatX poseCovariance() const override;
  Mat3 velocityCovariance() const override { return P_.block<3, 3>(3, 3); }

  /// Propagate over one IMU sample held for dt (public for tests).
  void propagate(const Vec3& gyro, const Vec3& acc, double dt);
  /// One scalar range update; false if gated out.
  /// With ref: a TDOA update, h = ||p + R lever - bs|| - ||p + R lever - ref||.
  bool updateRange(const Vec3& bs, double range_m, double sigma_m, const Vec3* ref = nullptr);
  /// TOA, RTT and TDOA.
  MeasurementTypeSet acceptedTypes() const override {
    return kRangeTypes | measurementTypeBit(MeasurementType::kTdoa);
  }

 protected:
  void start(const NavState& x0) override;
  std::optional<NavState> advance(double t, const std::vector<ImuPiece>& imu,
                                         const std::vector<RangeMeasurement>& ranges, std::string* status) override;

 private:
  EskfParams p_;
  Vec3 pos_ = Vec3::Zero(), vel_ = Vec3::Zero(), ba_ = Vec3::Zero(), bg_ = Vec3::Zero();
  Mat3 R_ = Mat3::Identity();
  Mat15 P_ = Mat15::Zero();
  double t_ = 0.0;
  size_t updates_ = 0, gated_ = 0;
};

}  // namespace baseline
}  // namespace til
