/// @file so3.cpp
/// @brief SO(3) maps. Closed forms from Forster et al. (T-RO 2017) eqs. (3), (7), (8) and Sola et al. (2018)
/// eqs. (143)-(146); Taylor expansions below a small angle keep full double precision near 0.
#include "toa_imu_localization/common/so3.h"

#include <cmath>

namespace til {
namespace so3 {

namespace {
constexpr double kSmallAngle = 1e-4;  // below this, 4th-order Taylor terms are < 1e-17 relative
}

Mat3 hat(const Vec3& a) {
  Mat3 S;
  S << 0.0, -a.z(), a.y(), a.z(), 0.0, -a.x(), -a.y(), a.x(), 0.0;
  return S;
}

Mat3 Exp(const Vec3& phi) {
  const double th2 = phi.squaredNorm();
  const double th = std::sqrt(th2);
  const Mat3 W = hat(phi);
  double a, b;  // R = I + a W + b W^2
  if (th < kSmallAngle) {
    a = 1.0 - th2 / 6.0 + th2 * th2 / 120.0;
    b = 0.5 - th2 / 24.0 + th2 * th2 / 720.0;
  } else {
    a = std::sin(th) / th;
    b = (1.0 - std::cos(th)) / th2;
  }
  return Mat3::Identity() + a * W + b * W * W;
}

Vec3 Log(const Mat3& R) {
  // Quaternion route: robust at every angle including pi (Eigen picks the stable branch of the conversion).
  Quat q(R);
  q.normalize();
  if (q.w() < 0.0) q.coeffs() *= -1.0;  // shortest rotation, angle in [0, pi]
  const Vec3 v = q.vec();
  const double s = v.norm();
  if (s < 1e-12) return 2.0 * v / q.w();  // first order near identity: phi = 2 v / w
  const double angle = 2.0 * std::atan2(s, q.w());
  return (angle / s) * v;
}

Mat3 rightJacobian(const Vec3& phi) {
  const double th2 = phi.squaredNorm();
  const double th = std::sqrt(th2);
  const Mat3 W = hat(phi);
  double a, b;  // Jr = I - a W + b W^2
  if (th < kSmallAngle) {
    a = 0.5 - th2 / 24.0 + th2 * th2 / 720.0;
    b = 1.0 / 6.0 - th2 / 120.0 + th2 * th2 / 5040.0;
  } else {
    a = (1.0 - std::cos(th)) / th2;
    b = (th - std::sin(th)) / (th2 * th);
  }
  return Mat3::Identity() - a * W + b * W * W;
}

Mat3 rightJacobianInverse(const Vec3& phi) {
  const double th2 = phi.squaredNorm();
  const double th = std::sqrt(th2);
  const Mat3 W = hat(phi);
  double b;  // Jr^-1 = I + 1/2 W + b W^2
  if (th < kSmallAngle) {
    b = 1.0 / 12.0 + th2 / 720.0 + th2 * th2 / 30240.0;
  } else {
    b = 1.0 / th2 - (1.0 + std::cos(th)) / (2.0 * th * std::sin(th));
  }
  return Mat3::Identity() + 0.5 * W + b * W * W;
}

Mat3 leftJacobian(const Vec3& phi) { return rightJacobian(-phi); }

Mat3 gamma2(const Vec3& phi) {
  // integral_0^1 (1 - s) Exp(s phi) ds = 1/2 I + c1 W + c2 W^2 with
  // c1 = (th - sin th) / th^3, c2 = (th^2 / 2 + cos th - 1) / th^4.
  const double th2 = phi.squaredNorm();
  const double th = std::sqrt(th2);
  const Mat3 W = hat(phi);
  double c1, c2;
  if (th < 0.5) {
    // Both closed forms cancel catastrophically at small angles: use the series sum_k (-1)^k th^2k / (2k+3)!
    // and sum_k (-1)^k th^2k / (2k+4)!, truncated after th^8 (remainder < 3e-13 relative at th = 0.5).
    const double t4 = th2 * th2, t6 = t4 * th2, t8 = t4 * t4;
    c1 = 1.0 / 6.0 - th2 / 120.0 + t4 / 5040.0 - t6 / 362880.0 + t8 / 39916800.0;
    c2 = 1.0 / 24.0 - th2 / 720.0 + t4 / 40320.0 - t6 / 3628800.0 + t8 / 479001600.0;
  } else {
    c1 = (th - std::sin(th)) / (th2 * th);
    c2 = (0.5 * th2 + std::cos(th) - 1.0) / (th2 * th2);
  }
  return 0.5 * Mat3::Identity() + c1 * W + c2 * W * W;
}

Mat3 normalize(const Mat3& R) { return Quat(R).normalized().toRotationMatrix(); }

}  // namespace so3
}  // namespace til
