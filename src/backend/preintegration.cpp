#include "toa_imu_localization/backend/preintegration.h"

#include <cmath>
#include <string>

#include "toa_imu_localization/common/so3.h"

namespace til {
namespace backend {

std::vector<std::string> ImuNoiseParams::validate() const {
  std::vector<std::string> p;
  auto positive = [&](double v, const char* name) {
    if (!(v > 0.0) || !std::isfinite(v)) p.push_back(std::string(name) + " must be positive and finite, got " + std::to_string(v));
  };
  positive(gyro_noise_density, "gyro_noise_density");
  positive(acc_noise_density, "acc_noise_density");
  positive(gyro_random_walk, "gyro_random_walk");
  positive(acc_random_walk, "acc_random_walk");
  if (!(integration_sigma >= 0.0) || !std::isfinite(integration_sigma))
    p.push_back("integration_sigma must be >= 0 and finite, got " + std::to_string(integration_sigma));
  if (!gravity_world.allFinite()) p.push_back("gravity must be finite");
  return p;
}

Preintegration::Preintegration(const ImuNoiseParams& noise, const Vec6& bias_lin) : noise_(noise), bias_lin_(bias_lin) {}

void Preintegration::reset(const Vec6& bias_lin) { *this = Preintegration(noise_, bias_lin); }

bool Preintegration::integrate(const Vec3& gyro, const Vec3& acc, double dt) {
  return integrate(gyro, acc, dt, noise_.gyro_noise_density, noise_.acc_noise_density);
}

bool Preintegration::integrate(const Vec3& gyro, const Vec3& acc, double dt, double gyro_density, double acc_density) {
  if (!(gyro_density >= 0.0) || !(acc_density >= 0.0)) return false;
  if (!(dt > 0.0) || !std::isfinite(dt) || !gyro.allFinite() || !acc.allFinite()) return false;
  const Vec3 w = gyro - bias_lin_.head<3>();
  const Vec3 a = acc - bias_lin_.tail<3>();
  const Vec3 phi = w * dt;
  const Mat3 dRk = so3::Exp(phi);
  const Mat3 Jr = so3::rightJacobian(phi);
  const Mat3 Jl = so3::leftJacobian(phi);
  const Mat3 G2 = so3::gamma2(phi);
  const double dt2 = dt * dt;
  const Vec3 Jl_a = Jl * a, G2_a = G2 * a;
  const Mat3 Ha = so3::hat(a);

  // Covariance propagation, error state [dphi, dv, dp] (right perturbation of dR).
  Mat9 A = Mat9::Identity();
  A.block<3, 3>(0, 0) = dRk.transpose();
  A.block<3, 3>(3, 0) = -dR_ * so3::hat(Jl_a) * dt;
  A.block<3, 3>(6, 0) = -dR_ * so3::hat(G2_a) * dt2;
  A.block<3, 3>(6, 3) = Mat3::Identity() * dt;
  Eigen::Matrix<double, 9, 3> Bg, Ba;
  // In-interval sensitivity of Jl(phi) a and Gamma2(phi) a to phi (first order): -1/2 [a]x and -1/6 [a]x,
  // with dphi / d(gyro noise) = dt.
  Bg << Jr * dt, -0.5 * dR_ * Ha * dt2, -(1.0 / 6.0) * dR_ * Ha * dt2 * dt;
  Ba << Mat3::Zero(), dR_ * Jl * dt, dR_ * G2 * dt2;
  const double qg = gyro_density * gyro_density / dt;
  const double qa = acc_density * acc_density / dt;
  cov_ = A * cov_ * A.transpose() + qg * Bg * Bg.transpose() + qa * Ba * Ba.transpose();
  cov_.block<3, 3>(6, 6).diagonal().array() += noise_.integration_sigma * noise_.integration_sigma * dt;

  // Bias Jacobians (use dR_ and dR_dbg_ of the interval start, then update them). The gyro bias enters phi with
  // d phi / d b_g = -dt, hence the +1/2 [a]x dt^2 and +1/6 [a]x dt^3 terms.
  dP_dba_ += dV_dba_ * dt - dR_ * G2 * dt2;
  dP_dbg_ += dV_dbg_ * dt - dR_ * so3::hat(G2_a) * dR_dbg_ * dt2 + (1.0 / 6.0) * dR_ * Ha * dt2 * dt;
  dV_dba_ += -dR_ * Jl * dt;
  dV_dbg_ += -dR_ * so3::hat(Jl_a) * dR_dbg_ * dt + 0.5 * dR_ * Ha * dt2;
  dR_dbg_ = dRk.transpose() * dR_dbg_ - Jr * dt;

  // Mean (exact for constant w, a over the interval).
  dp_ += dv_ * dt + dR_ * G2_a * dt2;
  dv_ += dR_ * Jl_a * dt;
  dR_ = so3::normalize(dR_ * dRk);
  dt_sum_ += dt;
  ++n_;
  return true;
}

Mat3 Preintegration::correctedDeltaR(const Vec6& b) const {
  return dR_ * so3::Exp(dR_dbg_ * (b.head<3>() - bias_lin_.head<3>()));
}
Vec3 Preintegration::correctedDeltaV(const Vec6& b) const {
  const Vec6 db = b - bias_lin_;
  return dv_ + dV_dbg_ * db.head<3>() + dV_dba_ * db.tail<3>();
}
Vec3 Preintegration::correctedDeltaP(const Vec6& b) const {
  const Vec6 db = b - bias_lin_;
  return dp_ + dP_dbg_ * db.head<3>() + dP_dba_ * db.tail<3>();
}

void Preintegration::predict(const Pose3& Ti, const Vec3& vi, const Vec6& b, Pose3* Tj, Vec3* vj) const {
  const double T = dt_sum_;
  const Vec3& g = noise_.gravity_world;
  Tj->R_world_body = so3::normalize(Ti.R_world_body * correctedDeltaR(b));
  Tj->p_body_in_world = Ti.p_body_in_world + vi * T + 0.5 * g * T * T + Ti.R_world_body * correctedDeltaP(b);
  *vj = vi + g * T + Ti.R_world_body * correctedDeltaV(b);
}

}  // namespace backend
}  // namespace til
