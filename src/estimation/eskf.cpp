#include "toa_imu_localization/estimation/eskf.h"

#include "toa_imu_localization/common/so3.h"

namespace til {
namespace baseline {

// Error-state layout.
enum : int { kP = 0, kV = 3, kTh = 6, kBa = 9, kBg = 12 };

std::vector<std::string> EskfParams::validate() const {
  std::vector<std::string> p = input.validate();
  for (double v : {acc_noise_scale, gyro_noise_scale, acc_rw_scale, gyro_rw_scale, range_sigma_scale, init_pos_sigma_m,
                   init_vel_sigma_mps, init_rot_sigma_rad, init_bias_gyro_sigma, init_bias_acc_sigma})
    if (!(v > 0) || !std::isfinite(v)) {
      p.push_back("eskf noise scales and initial sigmas must be positive and finite");
      break;
    }
  if (!(gate_chi2 >= 0) || !std::isfinite(gate_chi2)) p.push_back("gate_chi2: must be >= 0");
  if (!lever_arm_body_m.allFinite()) p.push_back("lever_arm_body_m must be finite");
  return p;
}

ParamTable EskfParams::table() {
  ParamTable t = input.table();
  t.add("acc_noise_scale", &acc_noise_scale).add("gyro_noise_scale", &gyro_noise_scale);
  t.add("acc_rw_scale", &acc_rw_scale).add("gyro_rw_scale", &gyro_rw_scale);
  t.add("range_sigma_scale", &range_sigma_scale).add("gate_chi2", &gate_chi2);
  t.add("init_pos_sigma_m", &init_pos_sigma_m).add("init_vel_sigma_mps", &init_vel_sigma_mps);
  t.add("init_rot_sigma_rad", &init_rot_sigma_rad).add("init_bias_gyro_sigma", &init_bias_gyro_sigma);
  t.add("init_bias_acc_sigma", &init_bias_acc_sigma).add("lever_arm_body_m", &lever_arm_body_m);
  return t;
}

Eskf::Eskf(const EskfParams& p) : EpochFilterBase(p.input), p_(p) { throwIfInvalid("eskf parameters", p.validate()); }

void Eskf::start(const NavState& x0) {
  t_ = x0.t_s;
  pos_ = x0.pose.p_body_in_world;
  vel_ = x0.v_world;
  R_ = x0.pose.R_world_body;
  bg_ = x0.bias.head<3>();
  ba_ = x0.bias.tail<3>();
  P_.setZero();
  P_.block<3, 3>(kP, kP) = std::pow(p_.init_pos_sigma_m, 2) * Mat3::Identity();
  P_.block<3, 3>(kV, kV) = std::pow(p_.init_vel_sigma_mps, 2) * Mat3::Identity();
  P_.block<3, 3>(kTh, kTh) = std::pow(p_.init_rot_sigma_rad, 2) * Mat3::Identity();
  P_.block<3, 3>(kBa, kBa) = std::pow(p_.init_bias_acc_sigma, 2) * Mat3::Identity();
  P_.block<3, 3>(kBg, kBg) = std::pow(p_.init_bias_gyro_sigma, 2) * Mat3::Identity();
}

void Eskf::propagate(const Vec3& gyro, const Vec3& acc, double dt) {
  if (!(dt > 0.0)) return;
  const Vec3& g = inputParams().imu.gravity_world;
  const Vec3 a = acc - ba_;
  const Vec3 w = gyro - bg_;
  const Vec3 acc_w = R_ * a + g;
  // Error-state transition (Sola eq. 270), built before the nominal update (it uses R at the start).
  Mat15 F = Mat15::Identity();
  F.block<3, 3>(kP, kV) = dt * Mat3::Identity();
  F.block<3, 3>(kV, kTh) = -R_ * so3::hat(a) * dt;
  F.block<3, 3>(kV, kBa) = -R_ * dt;
  F.block<3, 3>(kTh, kTh) = so3::Exp(w * dt).transpose();
  F.block<3, 3>(kTh, kBg) = -dt * Mat3::Identity();
  // Nominal state (eq. 260).
  pos_ += vel_ * dt + 0.5 * acc_w * dt * dt;
  vel_ += acc_w * dt;
  R_ = so3::normalize(R_ * so3::Exp(w * dt));
  // Covariance: P = F P F^T + Fi Qi Fi^T (Fi selects v, theta, a_b, w_b).
  const auto& n = inputParams().imu;
  P_ = F * P_ * F.transpose();
  P_.block<3, 3>(kV, kV).diagonal().array() += std::pow(n.acc_noise_density * p_.acc_noise_scale, 2) * dt;
  P_.block<3, 3>(kTh, kTh).diagonal().array() += std::pow(n.gyro_noise_density * p_.gyro_noise_scale, 2) * dt;
  P_.block<3, 3>(kBa, kBa).diagonal().array() += std::pow(n.acc_random_walk * p_.acc_rw_scale, 2) * dt;
  P_.block<3, 3>(kBg, kBg).diagonal().array() += std::pow(n.gyro_random_walk * p_.gyro_rw_scale, 2) * dt;
  t_ += dt;
}

bool Eskf::updateRange(const Vec3& bs, double range_m, double sigma_m, const Vec3* ref) {
  const Vec3 lever_w = R_ * p_.lever_arm_body_m;
  const Vec3 d = pos_ + lever_w - bs;
  double h = std::max(d.norm(), 1e-9);
  Vec3 u = d / h;
  if (ref) {  // TDOA: h = d_bs - d_ref, dh/dp = u_bs - u_ref
    const Vec3 dr = pos_ + lever_w - *ref;
    const double hr = std::max(dr.norm(), 1e-9);
    h -= hr;
    u -= dr / hr;
  }
  // H = dh/d(dx): dp -> u^T, dtheta -> u^T d(R Exp(dth) l)/d(dth) = -u^T R [l]x.
  Eigen::Matrix<double, 1, 15> H = Eigen::Matrix<double, 1, 15>::Zero();
  H.block<1, 3>(0, kP) = u.transpose();
  H.block<1, 3>(0, kTh) = -u.transpose() * R_ * so3::hat(p_.lever_arm_body_m);
  const double s = sigma_m * p_.range_sigma_scale;
  const double S = (H * P_ * H.transpose())(0, 0) + s * s;
  const double innov = range_m - h;
  if (p_.gate_chi2 > 0.0 && innov * innov / S > p_.gate_chi2) {
    ++gated_;
    return false;
  }
  const Eigen::Matrix<double, 15, 1> K = P_ * H.transpose() / S;
  const Eigen::Matrix<double, 15, 1> dx = K * innov;
  const Mat15 IKH = Mat15::Identity() - K * H;
  P_ = IKH * P_ * IKH.transpose() + K * (s * s) * K.transpose();  // Joseph form (eq. 276's stable variant)
  // Injection (eq. 282) and reset (eqs. 285-287).
  pos_ += dx.segment<3>(kP);
  vel_ += dx.segment<3>(kV);
  const Vec3 dth = dx.segment<3>(kTh);
  R_ = so3::normalize(R_ * so3::Exp(dth));
  ba_ += dx.segment<3>(kBa);
  bg_ += dx.segment<3>(kBg);
  Mat15 G = Mat15::Identity();
  G.block<3, 3>(kTh, kTh) = Mat3::Identity() - so3::hat(0.5 * dth);
  P_ = G * P_ * G.transpose();
  P_ = 0.5 * (P_ + P_.transpose());
  ++updates_;
  return true;
}

NavState Eskf::state() const {
  NavState s;
  s.t_s = t_;
  s.pose = Pose3{R_, pos_};
  s.v_world = vel_;
  s.bias << bg_, ba_;
  return s;
}

std::optional<NavState> Eskf::advance(double t, const std::vector<ImuPiece>& imu,
                                             const std::vector<RangeMeasurement>& ranges, std::string* status) {
  for (const auto& s : imu) propagate(s.gyro, s.acc, s.dt_s);
  t_ = t;
  size_t gated = 0;
  for (const auto& r : ranges)
    if (!updateRange(stations().at(r.bs_id), r.range_m, r.sigma_m,
                     r.type == MeasurementType::kTdoa ? &stations().at(r.ref_bs_id) : nullptr))
      ++gated;
  if (gated) {
    for (size_t i = 0; i < gated; ++i)
      reject("eskf_range_gated", "range innovation beyond the chi2 gate at t=" + std::to_string(t));
    *status = "gated";
  }
  if (!pos_.allFinite() || !P_.allFinite()) {
    // Divergence: not expected with sane inputs; counted and reported.
    reject("eskf_diverged", "non-finite state at t=" + std::to_string(t));
    *status = "diverged";
  }
  return state();
}

std::map<std::string, double> Eskf::diagnostics() const {
  return {{"range_updates", double(updates_)}, {"ranges_gated", double(gated_)},
          {"ranges_at_start_unused", double(ranges_at_start_)}};
}

MatX Eskf::poseCovariance() const {
  MatX c(6, 6);
  c.block<3, 3>(0, 0) = P_.block<3, 3>(6, 6);
  c.block<3, 3>(0, 3) = P_.block<3, 3>(6, 0);
  c.block<3, 3>(3, 0) = P_.block<3, 3>(0, 6);
  c.block<3, 3>(3, 3) = P_.block<3, 3>(0, 0);
  return c;
}

}  // namespace baseline
}  // namespace til
