// SO(3) helpers: Exp/Log round trips near 0 and near pi, Jacobian definitions checked by finite differences.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "toa_imu_localization/common/so3.h"

using namespace til;

namespace {
Vec3 randomAxis(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Vec3(n(rng), n(rng), n(rng)).normalized();
}
// Reference Exp from Eigen's AngleAxis (an independent implementation).
Mat3 eigenExp(const Vec3& phi) {
  const double th = phi.norm();
  if (th == 0.0) return Mat3::Identity();
  return Eigen::AngleAxisd(th, phi / th).toRotationMatrix();
}
}  // namespace

TEST(So3, HatIsCrossProduct) {
  const Vec3 a(0.3, -1.2, 2.0), b(-0.7, 0.4, 1.1);
  EXPECT_LT((so3::hat(a) * b - a.cross(b)).norm(), 1e-15);
}

TEST(So3, ExpMatchesAngleAxisAtAllScales) {
  std::mt19937 rng(1);
  for (double th : {0.0, 1e-12, 1e-8, 1e-5, 1e-4, 1e-3, 0.1, 1.0, 2.5, M_PI - 1e-6, M_PI}) {
    const Vec3 phi = th * randomAxis(rng);
    EXPECT_LT((so3::Exp(phi) - eigenExp(phi)).norm(), 1e-14) << "angle " << th;
  }
}

TEST(So3, LogInvertsExpNearZeroAndNearPi) {
  std::mt19937 rng(2);
  for (double th : {1e-12, 1e-8, 1e-5, 1e-3, 0.5, 2.0, 3.0, M_PI - 1e-3, M_PI - 1e-7}) {
    for (int k = 0; k < 10; ++k) {
      const Vec3 phi = th * randomAxis(rng);
      const Vec3 back = so3::Log(so3::Exp(phi));
      // Near pi the tolerance is set by the conditioning of the axis: |d phi| ~ eps / (pi - th).
      const double tol = 1e-12 + 1e-15 / std::max(1e-9, M_PI - th);
      EXPECT_LT((back - phi).norm(), std::max(tol, 1e-12 * th)) << "angle " << th;
    }
  }
  // At exactly pi the sign of the axis is ambiguous; the rotation must still come back.
  const Vec3 phi = M_PI * Vec3(0, 0, 1);
  EXPECT_LT((so3::Exp(so3::Log(so3::Exp(phi))) - so3::Exp(phi)).norm(), 1e-12);
  EXPECT_NEAR(so3::Log(so3::Exp(phi)).norm(), M_PI, 1e-12);
}

TEST(So3, RightJacobianDefinition) {
  // Exp(phi + d) ~= Exp(phi) Exp(Jr(phi) d) to first order: check with central differences.
  std::mt19937 rng(3);
  for (double th : {0.0, 1e-6, 1e-3, 0.3, 1.5, 3.0}) {
    const Vec3 phi = th * randomAxis(rng);
    const Mat3 Jr = so3::rightJacobian(phi);
    Mat3 Jnum;
    const double h = 1e-6;
    for (int i = 0; i < 3; ++i) {
      const Vec3 d = h * Vec3::Unit(i);
      Jnum.col(i) = (so3::Log(so3::Exp(phi).transpose() * so3::Exp(phi + d)) -
                     so3::Log(so3::Exp(phi).transpose() * so3::Exp(phi - d))) / (2 * h);
    }
    EXPECT_LT((Jr - Jnum).norm(), 1e-8) << "angle " << th;
  }
}

TEST(So3, RightJacobianInverseIsInverse) {
  std::mt19937 rng(4);
  for (double th : {0.0, 1e-9, 1e-5, 1e-4, 2e-4, 0.3, 2.0, 3.1}) {
    const Vec3 phi = th * randomAxis(rng);
    const Mat3 P = so3::rightJacobian(phi) * so3::rightJacobianInverse(phi);
    EXPECT_LT((P - Mat3::Identity()).norm(), 1e-12) << "angle " << th;
  }
}

TEST(So3, LeftJacobianAndGamma2AreTheirIntegrals) {
  // Jl(phi) = int_0^1 Exp(s phi) ds and Gamma2 = int_0^1 (1 - s) Exp(s phi) ds, by Simpson's rule on 2000 panels
  // (error ~ h^4 |phi|^4 / 180 < 1e-14 for |phi| <= 3).
  std::mt19937 rng(5);
  for (double th : {0.0, 1e-6, 1e-3, 0.2, 0.49, 0.51, 1.0, 3.0}) {
    const Vec3 phi = th * randomAxis(rng);
    const int n = 2000;
    Mat3 I1 = Mat3::Zero(), I2 = Mat3::Zero();
    for (int k = 0; k <= n; ++k) {
      const double s = double(k) / n;
      const double w = (k == 0 || k == n) ? 1.0 : (k % 2 ? 4.0 : 2.0);
      I1 += w * eigenExp(s * phi);
      I2 += w * (1.0 - s) * eigenExp(s * phi);
    }
    I1 /= 3.0 * n;
    I2 /= 3.0 * n;
    EXPECT_LT((so3::leftJacobian(phi) - I1).norm(), 1e-12) << th;
    EXPECT_LT((so3::gamma2(phi) - I2).norm(), 1e-12) << th;
  }
}
