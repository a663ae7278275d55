#include "toa_imu_localization/input/ground_truth_buffer.h"

#include "toa_imu_localization/common/input_checks.h"

#include <Eigen/QR>
#include <algorithm>
#include <cmath>

namespace til {
namespace pipeline {

std::optional<Pose3> poseFromRowMajor4x4(const std::vector<double>& m) {
  if (m.size() != 16) return std::nullopt;
  for (double v : m)
    if (!std::isfinite(v)) return std::nullopt;
  if (std::abs(m[12]) > 1e-9 || std::abs(m[13]) > 1e-9 || std::abs(m[14]) > 1e-9 || std::abs(m[15] - 1.0) > 1e-9)
    return std::nullopt;
  Mat3 R;
  R << m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10];
  if ((R.transpose() * R - Mat3::Identity()).norm() > 1e-2 || R.determinant() < 0.9) return std::nullopt;
  Pose3 T;
  T.R_world_body = Quat(R).normalized().toRotationMatrix();
  T.p_body_in_world = Vec3(m[3], m[7], m[11]);
  return T;
}

Pose3 compose(const Pose3& a, const Pose3& b) {
  return Pose3{a.R_world_body * b.R_world_body, a.R_world_body * b.p_body_in_world + a.p_body_in_world};
}

Pose3 inverse(const Pose3& a) {
  const Mat3 Rt = a.R_world_body.transpose();
  return Pose3{Rt, -Rt * a.p_body_in_world};
}

Pose3 toPose3(const StampedPose& s) { return Pose3{s.q_world_body.normalized().toRotationMatrix(), s.p_body_in_world}; }

StampedPose toStamped(double t_s, const Pose3& p) {
  StampedPose s;
  s.t_s = t_s;
  s.q_world_body = Quat(p.R_world_body).normalized();
  s.p_body_in_world = p.p_body_in_world;
  return s;
}

StampedPose bodyFromMarker(const StampedPose& marker, const Pose3& T_BS) {
  return toStamped(marker.t_s, compose(toPose3(marker), inverse(T_BS)));
}

StampedPose markerFromBody(const StampedPose& body, const Pose3& T_BS) {
  return toStamped(body.t_s, compose(toPose3(body), T_BS));
}

bool GroundTruthBuffer::add(const StampedPose& p) {
  if (!isFlightTime(p.t_s) || !p.p_body_in_world.allFinite() || !p.q_world_body.coeffs().allFinite() ||
      p.q_world_body.norm() < 1e-6)
    return false;
  if (!buf_.empty() && !(p.t_s > buf_.back().t_s)) return false;
  buf_.push_back(p);
  buf_.back().q_world_body.normalize();
  return true;
}

void GroundTruthBuffer::pruneBefore(double t_s) {
  while (buf_.size() > 2 && buf_[1].t_s <= t_s) buf_.pop_front();
}

std::optional<ReceiverState> GroundTruthBuffer::receiverAt(double t, const Vec3& antenna, double max_gap_s) const {
  if (buf_.size() < 2 || t < buf_.front().t_s || !(buf_.back().t_s > t)) return std::nullopt;
  // First pose strictly after t; the segment starts one before it.
  auto it = std::upper_bound(buf_.begin(), buf_.end(), t, [](double tt, const StampedPose& s) { return tt < s.t_s; });
  const StampedPose& b = *it;
  const StampedPose& a = *(it - 1);
  const double dt = b.t_s - a.t_s;
  if (!(dt > 0) || dt > max_gap_s) return std::nullopt;
  const Vec3 pa = a.p_body_in_world + a.q_world_body.toRotationMatrix() * antenna;
  const Vec3 pb = b.p_body_in_world + b.q_world_body.toRotationMatrix() * antenna;
  const double w = std::clamp((t - a.t_s) / dt, 0.0, 1.0);
  ReceiverState s;
  s.t_s = t;
  s.p_rx_in_world = (1.0 - w) * pa + w * pb;
  s.v_rx_in_world = (pb - pa) / dt;
  return s;
}

std::optional<Pose3> GroundTruthBuffer::poseAt(double t, double max_gap_s) const {
  if (buf_.empty() || t < buf_.front().t_s || t > buf_.back().t_s) return std::nullopt;
  auto it = std::lower_bound(buf_.begin(), buf_.end(), t, [](const StampedPose& s, double tt) { return s.t_s < tt; });
  if (it->t_s == t || it == buf_.begin()) return toPose3(*it);
  const StampedPose& b = *it;
  const StampedPose& a = *(it - 1);
  if (b.t_s - a.t_s > max_gap_s) return std::nullopt;
  const double w = (t - a.t_s) / (b.t_s - a.t_s);
  Pose3 p;
  p.R_world_body = a.q_world_body.slerp(w, b.q_world_body).normalized().toRotationMatrix();
  p.p_body_in_world = (1.0 - w) * a.p_body_in_world + w * b.p_body_in_world;
  return p;
}

Vec3 fitVelocity(const std::vector<std::pair<double, Vec3>>& pts) {
  if (pts.size() < 3) return Vec3::Zero();
  Eigen::MatrixXd A(pts.size(), 3), B(pts.size(), 3);
  for (size_t i = 0; i < pts.size(); ++i) {
    A.row(i) << 1.0, pts[i].first, pts[i].first * pts[i].first;
    B.row(i) = pts[i].second.transpose();
  }
  const Eigen::MatrixXd c = A.colPivHouseholderQr().solve(B);
  return c.row(1).transpose();
}

std::optional<NavState> GroundTruthBuffer::initialStateAt(double t0, double fit_window_s) const {
  if (buf_.empty() || buf_.back().t_s < t0 + fit_window_s) return std::nullopt;
  const auto pose = poseAt(t0);
  if (!pose) return std::nullopt;
  NavState x0;
  x0.t_s = t0;
  x0.pose = *pose;
  x0.v_world = velocityFromGroundTruth(buf_, t0, fit_window_s);
  return x0;
}

std::vector<double> eurocViconTBS() {
  return {0.33638, -0.01749, 0.94156, 0.06901, -0.02078, -0.99972, -0.01114, -0.02781,
          0.94150, -0.01582, -0.33665, -0.12395, 0.0, 0.0, 0.0, 1.0};
}

StampedPose viaViconMarker(const StampedPose& body, const Pose3& T_BS) {
  StampedPose m = markerFromBody(body, T_BS);
  m.q_world_body = m.q_world_body.normalized();  // the writer's message
  m.q_world_body.normalize();                     // GroundTruthInput::deliver
  return bodyFromMarker(m, T_BS);
}

}  // namespace pipeline
}  // namespace til
