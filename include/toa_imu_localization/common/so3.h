/// @file so3.h
/// @brief SO(3) helpers: hat, Exp, Log, right Jacobian and its inverse.
///
/// Conventions: Exp maps a rotation vector phi [rad] to R = exp([phi]x); the right Jacobian satisfies
/// Exp(phi + dphi) ~= Exp(phi) Exp(Jr(phi) dphi).
/// References: Forster et al., "On-Manifold Preintegration for Real-Time Visual-Inertial Odometry", T-RO 2017,
/// eqs. (3), (7), (8); Sola, Deray, Atchuthan, "A micro Lie theory for state estimation in robotics", 2018,
/// eqs. (143)-(146).
#pragma once

#include "toa_imu_localization/common/types.h"

namespace til {
namespace so3 {

/// Skew-symmetric matrix: hat(a) * b = a x b.
Mat3 hat(const Vec3& a);
/// Exponential map, exact near 0 (Taylor) and for any angle.
Mat3 Exp(const Vec3& phi);
/// Logarithm map; returns phi with |phi| <= pi, accurate near 0 and near pi.
Vec3 Log(const Mat3& R);
/// Right Jacobian Jr(phi).
Mat3 rightJacobian(const Vec3& phi);
/// Inverse of the right Jacobian.
Mat3 rightJacobianInverse(const Vec3& phi);
/// Left Jacobian Jl(phi) = Jr(-phi) = integral_0^1 Exp(s phi) ds.
Mat3 leftJacobian(const Vec3& phi);
/// Gamma2(phi) = integral_0^1 (1 - s) Exp(s phi) ds (exact position integral under a constant rate).
Mat3 gamma2(const Vec3& phi);
/// Project a near-rotation matrix back onto SO(3) (nearest rotation, via the quaternion).
Mat3 normalize(const Mat3& R);

}  // namespace so3
}  // namespace til
