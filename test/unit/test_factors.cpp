// Every factor's Jacobians against manifold central differences (helpers/factor_testing.h), at a zero-error
// point and at a non-zero-error point; robust kernels; whitening.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

#include "helpers/factor_testing.h"
#include "toa_imu_localization/backend/batch_solver.h"
#include "toa_imu_localization/backend/height_factor.h"
#include "toa_imu_localization/backend/imu_factor.h"
#include "toa_imu_localization/backend/preintegration.h"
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

TEST(HeightFactor, RangeOverTheFloorTiltedAndJacobians) {
  // Level at 1.5 m over a floor at 0.1 m: the range is 1.4 m; tilted, the ray is 1.4 / cos(tilt) long.
  Values x;
  x.insert(X(0), Variable::pose(Mat3::Identity(), Vec3(1, 2, 1.5)));
  x.insert(F(0), Variable::scalar(0.1));
  HeightFactor level(X(0), F(0), 1.4, 0.02);
  EXPECT_NEAR(level.evaluate(x, nullptr)[0], 0.0, 1e-12);
  EXPECT_TRUE(jacobiansMatch(level, x, kJacTol));
  Values t;
  t.insert(X(0), Variable::pose(so3::Exp(Vec3(0.3, 0.0, 0.7)), Vec3(1, 2, 1.5)));
  t.insert(F(0), Variable::scalar(0.1));
  const double cos_tilt = (so3::Exp(Vec3(0.3, 0.0, 0.7)) * Vec3::UnitZ()).z();  // the body z axis' tilt
  EXPECT_LT(cos_tilt, 0.99);
  HeightFactor tilted(X(0), F(0), 1.4 / cos_tilt, 0.02);
  EXPECT_NEAR(tilted.evaluate(t, nullptr)[0], 0.0, 1e-12);
  HeightFactor off(X(0), F(0), 1.2, 0.02);  // an obstacle 0.2 m high: r < 0
  EXPECT_LT(off.evaluate(t, nullptr)[0], -0.2);
  EXPECT_TRUE(jacobiansMatch(off, t, kJacTol));
  EXPECT_NEAR(off.sqrtInformation()(0, 0), 50.0, 1e-12);
  EXPECT_THROW(HeightFactor(X(0), F(0), NAN, 0.02), std::invalid_argument);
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

namespace {
// The point of the TDOA tests: a tilted pose X(0) with a lever arm, station L(2) at b and L(1) at ref.
struct TdoaPoint {
  Values x;
  Mat3 R = so3::Exp(Vec3(0.3, -0.1, 2.0));
  Vec3 p{1.0, 0.5, 1.4}, lever{0.1, -0.05, 0.2}, b{4.5, -4.5, 3.0}, ref{-4.5, -4.5, 0.5};
  TdoaPoint() {
    x.insert(X(0), Variable::pose(R, p));
    x.insert(L(2), Variable::vec3(b));
    x.insert(L(1), Variable::vec3(ref));
  }
};
}  // namespace

TEST(TdoaFactor, ResidualAndJacobiansWithLeverArmAndBiases) {
  TdoaPoint pt;
  Values& x = pt.x;
  const Mat3& R = pt.R;
  const Vec3 &p = pt.p, &lever = pt.lever, &b = pt.b, &ref = pt.ref;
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

// A fixed station (a constant position) gives the residual and the Jacobians of the other keys of the same factor
// with the station as a variable at that position, and has no key: the factors of fixed_stations.
TEST(RangeFactor, FixedStationsAreConstantsWithTheVariablesResidualAndJacobians) {
  TdoaPoint pt;
  Values& x = pt.x;
  const Mat3& R = pt.R;
  const Vec3 &p = pt.p, &lever = pt.lever, &b = pt.b, &ref = pt.ref;
  x.insert(RB(0, 2), Variable::scalar(0.31));
  x.insert(RB(0, 1), Variable::scalar(-0.12));
  x.insert(C(0), Variable::clock(299.79, 29.98));
  // Compares f (stations as variables) with g (some of them fixed): same residual, and each of g's keys has f's
  // Jacobian for that key. Exact equality: the same arithmetic on the same numbers.
  const auto same = [&](const Factor& f, const Factor& g, size_t keys_dropped) {
    ASSERT_EQ(g.keys().size() + keys_dropped, f.keys().size());
    std::vector<MatX> Jf, Jg;
    EXPECT_EQ(f.evaluate(x, &Jf)[0], g.evaluate(x, &Jg)[0]);
    ASSERT_EQ(Jg.size(), g.keys().size());
    for (size_t i = 0; i < g.keys().size(); ++i) {
      const size_t j = size_t(std::find(f.keys().begin(), f.keys().end(), g.keys()[i]) - f.keys().begin());
      ASSERT_LT(j, f.keys().size());
      EXPECT_EQ(Jf[j], Jg[i]) << "key " << i;
    }
    EXPECT_TRUE(jacobiansMatch(g, x, kJacTol));
  };
  const double d = (p + R * lever - b).norm();
  same(RangeFactor(X(0), L(2), d + 0.4, 0.1, lever), RangeFactor(X(0), StationRef::fixed(b), d + 0.4, 0.1, lever), 1);
  same(RangeFactor(X(0), L(2), d + 300.5, 0.1, lever, RB(0, 2), C(0)),
       RangeFactor(X(0), StationRef::fixed(b), d + 300.5, 0.1, lever, RB(0, 2), C(0)), 1);
  const auto tdoa = [&](const StationRef& s, const StationRef& r) {
    return TdoaFactor(X(0), s, r, 0.7, 0.1, lever, RB(0, 2), RB(0, 1));
  };
  const TdoaFactor both_variable = tdoa(StationRef::variable(L(2)), StationRef::variable(L(1)));
  same(both_variable, tdoa(StationRef::fixed(b), StationRef::variable(L(1))), 1);
  same(both_variable, tdoa(StationRef::variable(L(2)), StationRef::fixed(ref)), 1);
  same(both_variable, tdoa(StationRef::fixed(b), StationRef::fixed(ref)), 2);
  same(TdoaFactor(X(0), L(2), L(1), 0.7, 0.1), TdoaFactor(X(0), StationRef::fixed(b), StationRef::fixed(ref), 0.7, 0.1), 2);
  EXPECT_THROW(RangeFactor(X(0), StationRef::fixed(Vec3(NAN, 0, 0)), 3.0, 0.1), std::invalid_argument);
  EXPECT_THROW(TdoaFactor(X(0), StationRef::fixed(b), StationRef::fixed(Vec3(0, INFINITY, 0)), 0.3, 0.1),
               std::invalid_argument);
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

// ---- Max-mixture (Olson and Agarwal, IJRR 2013) ----

namespace {

constexpr double kPi = 3.14159265358979323846;

// A range factor whose residual r (measured - predicted) is exactly r_m: BS at (10, 0, 0), pose at the origin.
struct MixtureSetup {
  Values x;
  MixtureSetup() {
    x.insert(X(0), Variable::pose(Mat3::Identity(), Vec3::Zero()));
    x.insert(L(1), Variable::vec3(Vec3(10, 0, 0)));
  }
};

// -log of the mixture's larger weighted density, from the Gaussian pdf written out (independent of the kernel).
double negLogMaxMixture(double r, double sigma, double w, double s, double mu) {
  auto pdf = [](double v, double m, double sd) {
    return std::exp(-0.5 * (v - m) * (v - m) / (sd * sd)) / (std::sqrt(2.0 * kPi) * sd);
  };
  return -std::log(std::max((1.0 - w) * pdf(r, 0.0, sigma), w * pdf(r, mu, s * sigma)));
}

// Where (1 - w) N(r; 0, sigma) = w N(r; mu, s sigma), by bisection on [lo, hi] (the sign of the log ratio
// changes there).
double likelihoodCrossing(double lo, double hi, double sigma, double w, double s, double mu) {
  auto f = [&](double r) {
    const double los = std::log(1.0 - w) - std::log(sigma) - 0.5 * r * r / (sigma * sigma);
    const double nlos = std::log(w) - std::log(s * sigma) - 0.5 * (r - mu) * (r - mu) / (s * s * sigma * sigma);
    return los - nlos;
  };
  const double flo = f(lo);
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    ((f(mid) > 0.0) == (flo > 0.0) ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// The linearised (whitened, kernel-applied) factor as a factor of its own, so that the shared helper checks the
// Jacobian the solvers see: for the max-mixture it is the chosen component's exact derivative (no IRLS weight).
class Linearized : public Factor {
 public:
  explicit Linearized(const Factor& f) : Factor(f.keys(), MatX::Identity(f.residualDim(), f.residualDim())), f_(f) {}
  VecX evaluate(const Values& x, std::vector<MatX>* J) const override {
    VecX b;
    std::vector<MatX> A;
    f_.linearize(x, b, A);
    if (J) *J = A;
    return b;
  }

 private:
  const Factor& f_;
};

}  // namespace

TEST(MaxMixture, SwitchesWhereTheLikelihoodsCross) {
  const double sigma = 0.1, w = 0.2, s = 10.0, mu = 1.0;
  const auto kernel = RobustKernel::fromString("max_mixture", 3.0, w, s, mu);
  const MixtureSetup set;
  // The crossing on the late side and on the early side (the NLOS mean 1 m makes them asymmetric).
  const double r_late = likelihoodCrossing(0.0, 5.0, sigma, w, s, mu);
  const double r_early = likelihoodCrossing(-5.0, 0.0, sigma, w, s, mu);
  ASSERT_GT(r_late, 0.0);
  ASSERT_LT(r_early, 0.0);
  EXPECT_LT(r_late, -r_early);  // the NLOS component sits on the late side: it takes over sooner there
  VecX b;
  std::vector<MatX> A;
  const double d = 1e-6;  // 1 um either side of the crossing: far above the bisection's ~1e-15 m resolution
  for (double r_star : {r_late, r_early}) {
    for (double r : {r_star - d, r_star + d}) {
      RangeFactor f(X(0), L(1), 10.0 + r, sigma);
      f.setRobustKernel(kernel);
      f.linearize(set.x, b, A);
      const bool nlos = std::abs(r) > std::abs(r_star);
      if (nlos) {
        EXPECT_NEAR(b[0], (r - mu) / (s * sigma), 1e-9) << "r " << r;
        EXPECT_NEAR(A[1](0, 0), -1.0 / (s * sigma), 1e-12) << "r " << r;  // d r / d bs_x = u_x = -1 here
      } else {
        EXPECT_NEAR(b[0], r / sigma, 1e-9) << "r " << r;
        EXPECT_NEAR(A[1](0, 0), -1.0 / sigma, 1e-12) << "r " << r;
      }
    }
  }
  // The cost is -log of the larger weighted density, shifted so that a zero residual costs 0: continuous at
  // the crossings and equal to the LOS quadratic inside them. 1e-9: doubles on costs of order 1..1e3.
  const double c0 = negLogMaxMixture(0.0, sigma, w, s, mu);
  for (double r : {-3.0, -1.0, r_early, -0.1, 0.0, 0.05, 0.2, r_late, 0.8, 1.0, 4.0, 20.0}) {
    RangeFactor f(X(0), L(1), 10.0 + r, sigma);
    f.setRobustKernel(kernel);
    EXPECT_NEAR(f.error(set.x), negLogMaxMixture(r, sigma, w, s, mu) - c0, 1e-9) << "r " << r;
    EXPECT_NEAR(f.linearize(set.x, b, A), f.error(set.x), 1e-12) << "r " << r;
  }
  // TDOA has no late direction: its NLOS component is zero-mean, so the crossings are symmetric.
  const double r_sym = likelihoodCrossing(0.0, 5.0, sigma, w, s, 0.0);
  TdoaFactor t_in(X(0), L(1), L(2), r_sym - d, sigma), t_out(X(0), L(1), L(2), -(r_sym + d), sigma);
  Values xt = set.x;
  xt.insert(L(2), Variable::vec3(Vec3(10, 0, 0)));  // both BSs at one place: predicted difference 0
  t_in.setRobustKernel(kernel);
  t_out.setRobustKernel(kernel);
  t_in.linearize(xt, b, A);
  EXPECT_NEAR(b[0], (r_sym - d) / sigma, 1e-9);
  t_out.linearize(xt, b, A);
  EXPECT_NEAR(b[0], -(r_sym + d) / (s * sigma), 1e-9);
}

TEST(MaxMixture, JacobiansOfTheChosenComponent) {
  const auto kernel = RobustKernel::maxMixture(0.2, 10.0, 1.0);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  Values x;
  x.insert(X(0), Variable::pose(so3::Exp(Vec3(0.3, -0.2, 0.9)), Vec3(1, 2, 1.5)));
  x.insert(L(1), Variable::vec3(Vec3(8, -3, 4)));
  x.insert(RB(0, 1), Variable::scalar(0.2));
  const Vec3 lever(0.1, -0.05, 0.02);
  const double dist = (x.at(X(0)).R * lever + Vec3(x.at(X(0)).x.head<3>()) - x.vec3(L(1))).norm();
  // Residuals well inside the LOS region (0.05 m, 0.5 sigma) and well inside the NLOS one (3 m, -2 m); the
  // crossings of these parameters are near +0.28 m and -0.30 m (see the test above), far from all three.
  for (double r : {0.05, 3.0, -2.0}) {
    for (int k = 0; k < 3; ++k) {
      RangeFactor f(X(0), L(1), dist + 0.2 + r + 0.001 * U(rng), 0.1, lever, RB(0, 1));
      f.setRobustKernel(kernel);
      EXPECT_TRUE(jacobiansMatch(Linearized(f), x, kJacTol)) << "r " << r;
    }
  }
}

TEST(MaxMixture, RefusesBadParameters) {
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  for (double w : {0.0, 1.0, -0.1, nan}) EXPECT_THROW(RobustKernel::maxMixture(w, 10.0, 0.0), std::invalid_argument);
  for (double s : {1.0, 0.5, nan, inf}) EXPECT_THROW(RobustKernel::maxMixture(0.2, s, 0.0), std::invalid_argument);
  for (double mu : {-0.1, nan, inf}) EXPECT_THROW(RobustKernel::maxMixture(0.2, 10.0, mu), std::invalid_argument);
  EXPECT_NO_THROW(RobustKernel::maxMixture(0.5, 1.5, 0.0));
}

// A static position from ranges of 8 BSs, 20 % of them +2..20 m late (docs/faults.md `outliers=0.2:2:20`), solved
// by batch LM from 1 m off: the max-mixture's error is at least as small as Huber's (k = 3, the default).
TEST(MaxMixture, StaticPositionWithOutliersAtLeastAsGoodAsHuber) {
  const double sigma = 0.1;
  const std::vector<Vec3> bs = {{-10, -10, 0}, {10, -10, 0}, {10, 10, 0}, {-10, 10, 0},
                                {-10, 0, 5},   {10, 0, 6},   {0, -10, 4}, {0, 10, 7}};
  const Vec3 p_true(1.0, -2.0, 1.5);
  double err_huber = 0.0, err_mix = 0.0, err_none = 0.0;
  const int seeds = 10;
  for (int seed = 1; seed <= seeds; ++seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> N(0.0, sigma);
    std::uniform_real_distribution<double> U01(0.0, 1.0), Uout(2.0, 20.0);
    std::vector<std::pair<int, double>> ranges;
    for (int k = 0; k < 10; ++k)
      for (int i = 0; i < int(bs.size()); ++i) {
        double rho = (p_true - bs[i]).norm() + N(rng);
        if (U01(rng) < 0.2) rho += Uout(rng);
        ranges.push_back({i, rho});
      }
    auto solve = [&](const RobustKernel& kernel) {
      Values x;
      FactorList fs;
      x.insert(X(0), Variable::pose(Mat3::Identity(), p_true + Vec3(0.6, -0.5, 0.6)));
      VecX sp(6);
      sp << 1e-3, 1e-3, 1e-3, 1e3, 1e3, 1e3;  // rotation held (unobservable without a lever arm), position free
      fs.push_back(std::make_shared<PriorFactor>(X(0), Variable::pose(Mat3::Identity(), Vec3::Zero()), sp));
      for (size_t i = 0; i < bs.size(); ++i) {
        x.insert(L(i), Variable::vec3(bs[i]));
        fs.push_back(std::make_shared<PriorFactor>(L(i), Variable::vec3(bs[i]), VecX::Constant(3, 1e-6)));
      }
      for (const auto& m : ranges) {
        auto f = std::make_shared<RangeFactor>(X(0), L(m.first), m.second, sigma);
        f->setRobustKernel(kernel);
        fs.push_back(f);
      }
      optimizeBatch(fs, x);
      return (Vec3(x.at(X(0)).x.head<3>()) - p_true).norm();
    };
    err_none += solve(RobustKernel::none()) / seeds;
    err_huber += solve(RobustKernel::huber(3.0)) / seeds;
    err_mix += solve(RobustKernel::fromString("max_mixture", 3.0)) / seeds;  // the default mixture parameters
  }
  std::printf("static position error, mean of %d seeds: none %.4f m, huber %.4f m, max_mixture %.4f m\n", seeds,
              err_none, err_huber, err_mix);
  EXPECT_LE(err_mix, err_huber);
  EXPECT_LT(err_huber, err_none);  // the outliers matter: else the comparison would say nothing
}

TEST(ImuFactor, RepairsACovarianceThatIsNotPositiveDefinite) {
  // An interval with no IMU time in it has a zero covariance: the factor is built with a floored covariance and
  // says so, instead of throwing from inside an update.
  ImuNoiseParams noise;
  Preintegration empty(noise);
  std::unique_ptr<ImuFactor> f;
  ASSERT_NO_THROW(f = std::make_unique<ImuFactor>(X(0), V(0), B(0), X(1), V(1), empty));
  EXPECT_TRUE(f->covarianceRepaired());
  EXPECT_TRUE(f->sqrtInformation().allFinite());
  // A normal interval is left exactly as it was.
  Preintegration pim(noise);
  for (int i = 0; i < 20; ++i) pim.integrate(Vec3(0.1, -0.2, 0.05), Vec3(0.3, 0.1, 9.81), 0.005);
  ImuFactor g(X(0), V(0), B(0), X(1), V(1), pim);
  EXPECT_FALSE(g.covarianceRepaired());
  EXPECT_NEAR((g.sqrtInformation() - sqrtInformationFromCovariance(pim.covariance())).norm(), 0.0, 1e-9 * g.sqrtInformation().norm());
  // A matrix with a negative eigenvalue is raised to the floor, and the result is positive definite.
  MatX S = MatX::Identity(3, 3);
  S(2, 2) = -1e-3;
  bool repaired = false;
  const MatX R = repairedCovariance(S, 1e-12, 1e-15, &repaired);
  EXPECT_TRUE(repaired);
  EXPECT_EQ(Eigen::LLT<MatX>(R).info(), Eigen::Success);
  EXPECT_NEAR(R(2, 2), 1e-12, 1e-15);
  // Not finite: nothing can be made of it, a clear error.
  S(0, 0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(repairedCovariance(S, 1e-12, 1e-15, nullptr), std::invalid_argument);
  // A zero-length bias random walk does not throw either.
  EXPECT_NO_THROW(BiasRandomWalkFactor(B(0), B(1), 1e-5, 1e-3, 0.0));
}
