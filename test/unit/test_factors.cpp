// Every factor's Jacobians against manifold central differences (helpers/factor_testing.h), at a zero-error
// point and at a non-zero-error point; robust kernels; whitening.
#include <gtest/gtest.h>

#include <random>

#include "helpers/factor_testing.h"
#include "toa_imu_localization/backend/imu_factor.h"
#include "toa_imu_localization/backend/prior_factors.h"
#include "toa_imu_localization/backend/range_error_factors.h"
#include "toa_imu_localization/backend/range_factor.h"
#include "toa_imu_localization/common/so3.h"

using namespace til;
using namespace til::backend;
using til::testing::jacobiansMatch;

namespace {

// Central differences with h = 1e-6 have truncation error ~h^2 |r'''| and round-off ~1e-16 |r| / h; for these
// residuals (|r| <= 1e2, smooth) both stay below 1e-7 relative to the Jacobian's size, hence 1e-6.
constexpr double kJacTol = 1e-6;

Preintegration makePim(const Vec6& bias_lin, std::mt19937_64& rng) {
  std::normal_distribution<double> N01(0.0, 1.0);
  Preintegration p(ImuNoiseParams{}, bias_lin);
  for (int k = 0; k < 20; ++k)
    p.integrate(Vec3(0.3, -0.5, 0.7) + 0.1 * Vec3(N01(rng), N01(rng), N01(rng)),
                Vec3(0.5, 0.3, 9.8) + 0.3 * Vec3(N01(rng), N01(rng), N01(rng)), 0.005);
  return p;
}

}  // namespace

TEST(ImuFactor, ZeroResidualAtThePredictionAndJacobians) {
  std::mt19937_64 rng(1);
  Vec6 b;
  b << 0.01, -0.02, 0.005, 0.1, 0.05, -0.1;
  const Preintegration pim = makePim(b, rng);
  const Pose3 Ti{so3::Exp(Vec3(0.2, -0.1, 1.0)), Vec3(1, 2, 3)};
  const Vec3 vi(0.5, -0.2, 0.1);
  Pose3 Tj;
  Vec3 vj;
  pim.predict(Ti, vi, b, &Tj, &vj);
  Values x;
  x.insert(X(0), Variable::pose(Ti.R_world_body, Ti.p_body_in_world));
  x.insert(V(0), Variable::vec3(vi));
  x.insert(B(0), Variable::bias(b.head<3>(), b.tail<3>()));
  x.insert(X(1), Variable::pose(Tj.R_world_body, Tj.p_body_in_world));
  x.insert(V(1), Variable::vec3(vj));
  ImuFactor f(X(0), V(0), B(0), X(1), V(1), pim);
  EXPECT_LT(f.evaluate(x, nullptr).norm(), 1e-12);
  EXPECT_TRUE(jacobiansMatch(f, x, kJacTol));
}

TEST(ImuFactor, JacobiansAwayFromZeroErrorAndWithBiasCorrection) {
  std::mt19937_64 rng(2);
  Vec6 b_lin;
  b_lin << 0.01, -0.02, 0.005, 0.1, 0.05, -0.1;
  const Preintegration pim = makePim(b_lin, rng);
  Values x;
  x.insert(X(0), Variable::pose(so3::Exp(Vec3(0.2, -0.1, 1.0)), Vec3(1, 2, 3)));
  x.insert(V(0), Variable::vec3(Vec3(0.5, -0.2, 0.1)));
  Vec6 b = b_lin;
  b << 0.03, -0.01, 0.0, 0.2, -0.05, 0.0;  // bias away from the linearisation bias
  x.insert(B(0), Variable::bias(b.head<3>(), b.tail<3>()));
  x.insert(X(1), Variable::pose(so3::Exp(Vec3(0.25, -0.05, 1.1)), Vec3(1.1, 2.05, 2.9)));
  x.insert(V(1), Variable::vec3(Vec3(0.6, -0.1, 0.0)));
  ImuFactor f(X(0), V(0), B(0), X(1), V(1), pim);
  EXPECT_GT(f.evaluate(x, nullptr).norm(), 1e-3);
  EXPECT_TRUE(jacobiansMatch(f, x, kJacTol));
}

TEST(BiasRandomWalkFactor, ResidualSigmasAndJacobians) {
  BiasRandomWalkFactor f(B(0), B(1), 2e-5, 3e-3, 0.1);
  Values x;
  x.insert(B(0), Variable::bias(Vec3(0.01, 0.02, 0.03), Vec3(0.1, 0.2, 0.3)));
  x.insert(B(1), Variable::bias(Vec3(0.011, 0.02, 0.03), Vec3(0.1, 0.2, 0.4)));
  const VecX r = f.evaluate(x, nullptr);
  EXPECT_NEAR(r[0], 0.001, 1e-15);
  EXPECT_NEAR(r[5], 0.1, 1e-15);
  // sigma = rw * sqrt(dt)
  EXPECT_NEAR(f.sqrtInformation()(0, 0), 1.0 / (2e-5 * std::sqrt(0.1)), 1e-6);
  EXPECT_NEAR(f.sqrtInformation()(4, 4), 1.0 / (3e-3 * std::sqrt(0.1)), 1e-9);
  EXPECT_TRUE(jacobiansMatch(f, x, kJacTol));
}

TEST(RangeFactor, ResidualAndJacobiansWithAndWithoutLeverArm) {
  Values x;
  x.insert(X(0), Variable::pose(so3::Exp(Vec3(0.3, 0.2, -0.5)), Vec3(1, 2, 1.5)));
  x.insert(L(1), Variable::vec3(Vec3(-10, -7, 2)));
  const double d_true = (Vec3(1, 2, 1.5) - Vec3(-10, -7, 2)).norm();
  RangeFactor exact(X(0), L(1), d_true, 0.2);
  EXPECT_NEAR(exact.evaluate(x, nullptr)[0], 0.0, 1e-12);
  EXPECT_TRUE(jacobiansMatch(exact, x, kJacTol));
  RangeFactor off(X(0), L(1), d_true + 0.7, 0.2, Vec3(0.1, -0.05, 0.2));
  EXPECT_GT(std::abs(off.evaluate(x, nullptr)[0]), 0.5);
  EXPECT_TRUE(jacobiansMatch(off, x, kJacTol));
  // Whitening: 1 / sigma.
  EXPECT_NEAR(off.sqrtInformation()(0, 0), 5.0, 1e-12);
  // A lever arm moves the antenna: the residual changes by the projection of R l on the line of sight.
  const Vec3 p_ant = Vec3(1, 2, 1.5) + so3::Exp(Vec3(0.3, 0.2, -0.5)) * Vec3(0.1, -0.05, 0.2);
  EXPECT_NEAR(off.evaluate(x, nullptr)[0], d_true + 0.7 - (p_ant - Vec3(-10, -7, 2)).norm(), 1e-12);
}

TEST(RangeFactor, RejectsNonFiniteRange) {
  EXPECT_THROW(RangeFactor(X(0), L(1), NAN, 0.2), std::invalid_argument);
  EXPECT_THROW(RangeFactor(X(0), L(1), 3.0, 0.0), std::invalid_argument);
}

TEST(RangeFactor, BiasAndClockTermsAndJacobians) {
  Values x;
  const Mat3 R = so3::Exp(Vec3(-0.2, 0.4, 1.1));
  x.insert(X(0), Variable::pose(R, Vec3(0.5, -1, 1.2)));
  x.insert(L(2), Variable::vec3(Vec3(4.5, 4.5, 1.0)));
  x.insert(RB(0, 2), Variable::scalar(0.31));
  x.insert(C(0), Variable::clock(299.79, 29.98));  // 1 us offset, 0.1 ppm drift, as ranges
  const Vec3 lever(0.05, 0.02, -0.1);
  const double d = (Vec3(0.5, -1, 1.2) + R * lever - Vec3(4.5, 4.5, 1.0)).norm();
  RangeFactor biased(X(0), L(2), d + 0.5, 0.1, lever, RB(0, 2));
  EXPECT_TRUE(biased.hasBias());
  EXPECT_FALSE(biased.hasClock());
  EXPECT_NEAR(biased.evaluate(x, nullptr)[0], 0.5 - 0.31, 1e-12);
  EXPECT_TRUE(jacobiansMatch(biased, x, kJacTol));
  RangeFactor pseudo(X(0), L(2), d + 299.79 + 0.2, 0.1, lever, std::nullopt, C(0));
  EXPECT_EQ(pseudo.keys().size(), 3u);
  EXPECT_NEAR(pseudo.evaluate(x, nullptr)[0], 0.2, 1e-9);
  EXPECT_TRUE(jacobiansMatch(pseudo, x, kJacTol));
  RangeFactor both(X(0), L(2), d + 299.79 + 0.31, 0.1, lever, RB(0, 2), C(0));
  EXPECT_NEAR(both.evaluate(x, nullptr)[0], 0.0, 1e-9);
  EXPECT_TRUE(jacobiansMatch(both, x, kJacTol));
}

TEST(TdoaFactor, ResidualAndJacobiansWithLeverArmAndBiases) {
  Values x;
  const Mat3 R = so3::Exp(Vec3(0.3, -0.1, 2.0));
  const Vec3 p(1.0, 0.5, 1.4), lever(0.1, -0.05, 0.2), b(4.5, -4.5, 3.0), ref(-4.5, -4.5, 0.5);
  x.insert(X(0), Variable::pose(R, p));
  x.insert(L(2), Variable::vec3(b));
  x.insert(L(1), Variable::vec3(ref));
  const Vec3 a = p + R * lever;
  const double tdoa = (a - b).norm() - (a - ref).norm();  // types.h: tdoa = d_bs - d_ref
  TdoaFactor exact(X(0), L(2), L(1), tdoa, 0.1, lever);
  EXPECT_NEAR(exact.evaluate(x, nullptr)[0], 0.0, 1e-12);
  EXPECT_TRUE(jacobiansMatch(exact, x, kJacTol));
  // Away from zero error, and without the lever arm: the residual is the measured minus the predicted difference.
  TdoaFactor off(X(0), L(2), L(1), tdoa + 0.8, 0.1);
  EXPECT_NEAR(off.evaluate(x, nullptr)[0], tdoa + 0.8 - ((p - b).norm() - (p - ref).norm()), 1e-12);
  EXPECT_TRUE(jacobiansMatch(off, x, kJacTol));
  EXPECT_NEAR(off.sqrtInformation()(0, 0), 10.0, 1e-12);
  // Biases: r = tdoa - (d_bs - d_ref + beta_bs - beta_ref).
  x.insert(RB(3, 2), Variable::scalar(0.4));
  x.insert(RB(3, 1), Variable::scalar(-0.1));
  TdoaFactor biased(X(0), L(2), L(1), tdoa + 0.5, 0.1, lever, RB(3, 2), RB(3, 1));
  EXPECT_EQ(biased.keys().size(), 5u);
  EXPECT_NEAR(biased.evaluate(x, nullptr)[0], 0.0, 1e-12);
  EXPECT_TRUE(jacobiansMatch(biased, x, kJacTol));
  EXPECT_THROW(TdoaFactor(X(0), L(1), L(1), 0.3, 0.1), std::invalid_argument);
  EXPECT_THROW(TdoaFactor(X(0), L(2), L(1), NAN, 0.1), std::invalid_argument);
  EXPECT_THROW(TdoaFactor(X(0), L(2), L(1), 0.3, 0.1, lever, RB(0, 2)), std::invalid_argument);
}

TEST(GaussMarkovFactor, RandomWalkAndFirstOrderDiscretisation) {
  Values x;
  x.insert(RB(0, 1), Variable::scalar(0.3));
  x.insert(RB(1, 1), Variable::scalar(0.25));
  const auto rw = GaussMarkovFactor::randomWalk(RB(0, 1), RB(1, 1), 0.02, 0.1);
  EXPECT_NEAR(rw.evaluate(x, nullptr)[0], -0.05, 1e-15);
  EXPECT_NEAR(rw.sqrtInformation()(0, 0), 1.0 / (0.02 * std::sqrt(0.1)), 1e-9);
  EXPECT_TRUE(jacobiansMatch(rw, x, kJacTol));
  // phi = exp(-T/tau); Var(w) = sigma^2 (1 - phi^2); residual around the mean mu.
  const double phi = std::exp(-0.1 / 20.0);
  const auto gm = GaussMarkovFactor::firstOrder(RB(0, 1), RB(1, 1), 0.5, 20.0, 0.1, 0.1);
  EXPECT_NEAR(gm.phi(), phi, 1e-15);
  EXPECT_NEAR(gm.evaluate(x, nullptr)[0], (0.25 - 0.1) - phi * (0.3 - 0.1), 1e-15);
  EXPECT_NEAR(gm.sqrtInformation()(0, 0), 1.0 / (0.5 * std::sqrt(1.0 - phi * phi)), 1e-6);
  EXPECT_TRUE(jacobiansMatch(gm, x, kJacTol));
  EXPECT_THROW(GaussMarkovFactor::firstOrder(RB(0, 1), RB(1, 1), 0.5, 0.0, 0.0, 0.1), std::invalid_argument);
  EXPECT_THROW(GaussMarkovFactor::randomWalk(RB(0, 1), RB(1, 1), 0.02, 0.0), std::invalid_argument);
}

TEST(MeanFactor, MeanOfScalarsAboutAValue) {
  Values x;
  for (int i = 1; i <= 4; ++i) x.insert(RB(2, i), Variable::scalar(0.1 * i));
  MeanFactor f({RB(2, 1), RB(2, 2), RB(2, 3), RB(2, 4)}, 0.01, 0.05);
  EXPECT_NEAR(f.evaluate(x, nullptr)[0], 0.25 - 0.05, 1e-15);
  EXPECT_NEAR(f.sqrtInformation()(0, 0), 100.0, 1e-12);
  EXPECT_TRUE(jacobiansMatch(f, x, kJacTol));
}

TEST(ClockFactor, TwoStateModelResidualNoiseAndJacobians) {
  Values x;
  x.insert(C(0), Variable::clock(299.79, 29.98));
  x.insert(C(1), Variable::clock(299.79 + 0.1 * 29.98 + 0.01, 29.98 - 0.002));
  ClockFactor f(C(0), C(1), 0.5, 2.0, 0.1);
  const VecX r = f.evaluate(x, nullptr);
  EXPECT_NEAR(r[0], 0.01, 1e-9);
  EXPECT_NEAR(r[1], -0.002, 1e-12);
  // Q of the two-state model: W^T W = Q^-1.
  const Eigen::Matrix2d Q = ClockFactor::processNoise(0.5, 2.0, 0.1);
  EXPECT_NEAR(Q(0, 0), 0.5 * 0.1 + 2.0 * 1e-3 / 3.0, 1e-15);
  EXPECT_NEAR(Q(0, 1), 2.0 * 0.01 / 2.0, 1e-15);
  EXPECT_NEAR(Q(1, 1), 2.0 * 0.1, 1e-15);
  const MatX info = f.sqrtInformation().transpose() * f.sqrtInformation();
  EXPECT_LT((info * Q - MatX::Identity(2, 2)).norm(), 1e-9);
  EXPECT_TRUE(jacobiansMatch(f, x, kJacTol));
}

TEST(PriorFactor, PoseVelocityBiasLandmark) {
  const Variable p0 = Variable::pose(so3::Exp(Vec3(0.1, 0.2, 0.3)), Vec3(1, 2, 3));
  VecX s6(6);
  s6 << 0.01, 0.01, 0.01, 0.1, 0.1, 0.1;
  PriorFactor fp(X(0), p0, s6);
  Values x;
  x.insert(X(0), p0);
  EXPECT_LT(fp.evaluate(x, nullptr).norm(), 1e-14);
  EXPECT_TRUE(jacobiansMatch(fp, x, kJacTol));
  x.at(X(0)) = Variable::pose(so3::Exp(Vec3(0.4, -0.2, 0.9)), Vec3(1.5, 2, 2));
  EXPECT_GT(fp.evaluate(x, nullptr).norm(), 0.1);
  EXPECT_TRUE(jacobiansMatch(fp, x, kJacTol));

  PriorFactor fv(V(0), Variable::vec3(Vec3(1, 0, 0)), VecX::Constant(3, 0.1));
  PriorFactor fb(B(0), Variable::bias(Vec3::Zero(), Vec3::Zero()), VecX::Constant(6, 0.1));
  PriorFactor fl(L(2), Variable::vec3(Vec3(7, 13, 3)), VecX::Constant(3, 1e-3));
  x.insert(V(0), Variable::vec3(Vec3(1.2, 0.3, -0.1)));
  x.insert(B(0), Variable::bias(Vec3(0.01, 0, 0), Vec3(0, 0.2, 0)));
  x.insert(L(2), Variable::vec3(Vec3(7.001, 13, 3)));
  for (const Factor* f : {static_cast<const Factor*>(&fv), static_cast<const Factor*>(&fb), static_cast<const Factor*>(&fl)})
    EXPECT_TRUE(jacobiansMatch(*f, x, kJacTol));
  EXPECT_NEAR(fl.error(x), 0.5 * 1.0, 1e-9);  // 1 mm off with a 1 mm sigma: cost 1/2
  EXPECT_THROW(PriorFactor(V(0), Variable::vec3(Vec3::Zero()), VecX::Constant(6, 0.1)), std::invalid_argument);
}

TEST(RobustKernel, HuberAndCauchyDownweightOutliers) {
  Values x;
  x.insert(X(0), Variable::pose(Mat3::Identity(), Vec3::Zero()));
  x.insert(L(1), Variable::vec3(Vec3(10, 0, 0)));
  RangeFactor inlier(X(0), L(1), 10.1, 0.1);   // 1 sigma
  RangeFactor outlier(X(0), L(1), 15.0, 0.1);  // 50 sigma
  VecX b;
  std::vector<MatX> A;
  auto huber = RobustKernel::huber(1.345);
  auto cauchy = RobustKernel::cauchy(2.0);
  // Inside the Huber threshold nothing changes.
  inlier.linearize(x, b, A);
  const double b_plain = b[0];
  RangeFactor inlier_h = inlier;
  inlier_h.setRobustKernel(huber);
  inlier_h.linearize(x, b, A);
  EXPECT_DOUBLE_EQ(b[0], b_plain);
  // Far outside: Huber weight k/e, cost linear; Cauchy much smaller still.
  RangeFactor out_h = outlier, out_c = outlier;
  out_h.setRobustKernel(huber);
  out_c.setRobustKernel(cauchy);
  const double e = 50.0;
  EXPECT_NEAR(out_h.error(x), 1.345 * (e - 0.5 * 1.345), 1e-9);
  EXPECT_NEAR(out_c.error(x), 0.5 * 4.0 * std::log1p(e * e / 4.0), 1e-9);
  EXPECT_LT(out_c.error(x), out_h.error(x));
  EXPECT_LT(out_h.error(x), outlier.error(x));
  out_h.linearize(x, b, A);
  EXPECT_NEAR(std::abs(b[0]), std::sqrt(1.345 / e) * e, 1e-9);
  EXPECT_THROW(RobustKernel::fromString("tukey", 1.0), std::invalid_argument);
}
