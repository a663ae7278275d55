#include "toa_imu_localization/estimation/static_alignment.h"

#include <cmath>

namespace til {
namespace pipeline {

StaticAlignmentResult alignStatic(const std::vector<ImuSample>& w, double yaw_rad, size_t min_samples,
                                  double max_acc_std, double max_gyro_std) {
  StaticAlignmentResult r;
  if (w.size() < min_samples) {
    r.problem = "only " + std::to_string(w.size()) + " IMU samples in the static window (need " +
                std::to_string(min_samples) + ")";
    return r;
  }
  Vec3 fm = Vec3::Zero(), gm = Vec3::Zero();
  for (const auto& s : w) {
    if (!s.acc_mps2.allFinite() || !s.gyro_radps.allFinite()) {
      r.problem = "non-finite IMU sample in the static window";
      return r;
    }
    fm += s.acc_mps2;
    gm += s.gyro_radps;
  }
  fm /= double(w.size());
  gm /= double(w.size());
  Vec3 fv = Vec3::Zero(), gv = Vec3::Zero();
  for (const auto& s : w) {
    fv += (s.acc_mps2 - fm).cwiseAbs2();
    gv += (s.gyro_radps - gm).cwiseAbs2();
  }
  r.acc_std_mps2 = std::sqrt(fv.maxCoeff() / double(w.size()));
  r.gyro_std_radps = std::sqrt(gv.maxCoeff() / double(w.size()));
  r.gyro_bias_radps = gm;
  r.mean_specific_force_mps2 = fm;
  if (std::abs(fm.norm() - kGravity) > 1.0) {
    r.problem = "mean specific force " + std::to_string(fm.norm()) + " m/s^2 is not gravity: not at rest";
    return r;
  }
  if (r.acc_std_mps2 > max_acc_std || r.gyro_std_radps > max_gyro_std) {
    r.problem = "the IMU is moving during the static window (acc std " + std::to_string(r.acc_std_mps2) +
                " m/s^2, gyro std " + std::to_string(r.gyro_std_radps) + " rad/s)";
    return r;
  }
  // Body z axis in world: f / |f| expressed in body is R^T e_z, so the body's "up" is known; build R = Rz(yaw) *
  // R_tilt with R_tilt the smallest rotation taking the body-frame up vector to the world z axis.
  const Vec3 up_body = fm.normalized();
  const Mat3 R_tilt = Quat::FromTwoVectors(up_body, Vec3::UnitZ()).toRotationMatrix();
  // Remove the yaw that FromTwoVectors may introduce, then apply the requested heading.
  const double yaw_tilt = std::atan2(R_tilt(1, 0), R_tilt(0, 0));
  r.R_world_body = Eigen::AngleAxisd(yaw_rad - yaw_tilt, Vec3::UnitZ()).toRotationMatrix() * R_tilt;
  r.ok = true;
  return r;
}

}  // namespace pipeline
}  // namespace til
