#include "toa_imu_localization/estimation/imu_odometry.h"

#include "toa_imu_localization/common/input_checks.h"
#include "toa_imu_localization/common/so3.h"
#include "toa_imu_localization/estimation/estimator.h"

namespace til {
namespace pipeline {

ImuOdometryParams ImuOdometryParams::from(const EstimatorParams& e) {
  ImuOdometryParams p;
  p.imu = e.imu;
  p.max_imu_gap_s = e.max_imu_gap_s;
  p.gap_gyro_noise_density = e.imu_gap_gyro_noise_density;
  p.gap_acc_noise_density = e.imu_gap_acc_noise_density;
  return p;
}

OdometryAnchor anchorOf(const StreamEstimator& est, const NavState& x) {
  OdometryAnchor a;
  a.state = x;
  const MatX c = est.poseVelocityCovariance();
  if (c.rows() == 9 && c.cols() == 9 && c.allFinite()) {
    a.cov = c;
    a.has_cov = true;
  }
  return a;
}

ImuOdometry::ImuOdometry(const ImuOdometryParams& p) : p_(p), pim_(p.imu) {}

void ImuOdometry::clear() {
  anchor_.reset();
  offered_.reset();
  buf_.clear();
}

void ImuOdometry::integrate(const ImuSample& held, double t_from, double t_to) {
  const double dt = t_to - t_from;
  if (!(dt > 0.0)) return;
  // A gap: the interval since the held sample is longer than max_imu_gap_s (as EpochSequencer marks its pieces).
  const bool gap = t_to - held.t_s > p_.max_imu_gap_s;
  if (gap) {
    pim_.integrate(held.gyro_radps, held.acc_mps2, dt, p_.gap_gyro_noise_density, p_.gap_acc_noise_density);
    gap_s_ += dt;
  } else {
    pim_.integrate(held.gyro_radps, held.acc_mps2, dt);
  }
  cursor_ = t_to;
}

void ImuOdometry::reanchor(const OdometryAnchor& a) {
  anchor_ = a;
  pim_.reset(a.state.bias);
  const double ta = a.state.t_s;
  cursor_ = ta;
  gap_s_ = 0.0;
  // Keep the last sample at or before the anchor (it is held over the anchor's time) and those after it.
  while (buf_.size() > 1 && buf_[1].t_s <= ta) buf_.pop_front();
  for (size_t i = 1; i < buf_.size(); ++i)
    if (buf_[i].t_s > ta) integrate(buf_[i - 1], std::max(cursor_, buf_[i - 1].t_s), buf_[i].t_s);
}

std::optional<OdometryOutput> ImuOdometry::addImu(const ImuSample& s) {
  std::optional<ImuSample> last;
  if (!buf_.empty()) last = buf_.back();
  if (last && std::isfinite(s.t_s) && s.t_s < last->t_s - p_.reset_on_time_jump_s) {
    clear();  // the stream started again: wait for the restarted estimator's anchor
    last.reset();
  }
  std::string detail;
  if (const char* why = imuRejection(s, last, &detail)) {
    rejected_.add(why);
    return std::nullopt;
  }
  buf_.push_back(s);
  if (offered_ && (!anchor_ || !(s.t_s - last_reanchor_t_ < p_.reanchor_min_s))) {
    const OdometryAnchor a = std::move(*offered_);
    offered_.reset();
    last_reanchor_t_ = s.t_s;
    buf_.pop_back();  // re-integrate up to the previous sample; this one is integrated below
    reanchor(a);
    buf_.push_back(s);
  }
  const double ta = anchor_ ? anchor_->state.t_s : -1e300;
  while (buf_.size() > 1 && buf_.front().t_s < s.t_s - p_.buffer_s && buf_[1].t_s <= std::max(ta, s.t_s - p_.buffer_s))
    buf_.pop_front();
  if (!anchor_) return std::nullopt;
  if (!(s.t_s > ta)) return std::nullopt;
  if (last && last->t_s <= s.t_s) integrate(*last, std::max(cursor_, last->t_s), s.t_s);
  else cursor_ = s.t_s;  // the first sample after the anchor with none before it: the propagation starts here
  if (s.t_s - ta - gap_s_ > p_.max_horizon_s) {
    ++stale_;
    return std::nullopt;
  }
  return output(s);
}

OdometryOutput ImuOdometry::output(const ImuSample& s) const {
  const OdometryAnchor& a = *anchor_;
  const NavState& xi = a.state;
  OdometryOutput o;
  o.state = xi;
  o.state.t_s = s.t_s;
  if (pim_.numSamples() > 0) pim_.predict(xi.pose, xi.v_world, xi.bias, &o.state.pose, &o.state.v_world);
  o.gyro_radps = s.gyro_radps - xi.bias.head<3>();
  if (!a.has_cov) return o;
  // Linearised propagation of [dtheta, dp, dv] (header comment); the preintegration covariance is [dphi, dv, dp].
  const Mat3& Ri = xi.pose.R_world_body;
  Mat9 A = Mat9::Identity();
  A.block<3, 3>(0, 0) = pim_.deltaR().transpose();
  A.block<3, 3>(3, 0) = -Ri * so3::hat(pim_.deltaP());
  A.block<3, 3>(3, 6) = pim_.deltaT() * Mat3::Identity();
  A.block<3, 3>(6, 0) = -Ri * so3::hat(pim_.deltaV());
  Mat9 B = Mat9::Zero();
  B.block<3, 3>(0, 0) = Mat3::Identity();  // dphi -> dtheta
  B.block<3, 3>(3, 6) = Ri;                // dp_pre -> dp
  B.block<3, 3>(6, 3) = Ri;                // dv_pre -> dv
  Mat9 P = A * a.cov * A.transpose() + B * pim_.covariance() * B.transpose();
  P = 0.5 * (P + P.transpose()).eval();
  o.pose_cov = P.topLeftCorner<6, 6>();
  o.vel_cov = P.bottomRightCorner<3, 3>();
  o.has_cov = true;
  return o;
}

}  // namespace pipeline
}  // namespace til
