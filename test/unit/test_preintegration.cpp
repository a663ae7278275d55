// IMU preintegration: an analytic constant-rate / constant-acceleration scenario, a Monte-Carlo check of the
// propagated covariance, bias Jacobians against re-integration, and rejection of bad samples.
#include <gtest/gtest.h>

#include <random>

#include "toa_imu_localization/backend/preintegration.h"
#include "toa_imu_localization/common/so3.h"

using namespace til;
using namespace til::backend;

namespace {
Mat3 eigenExp(const Vec3& phi) {
  const double th = phi.norm();
  return th == 0.0 ? Mat3::Identity() : Mat3(Eigen::AngleAxisd(th, phi / th).toRotationMatrix());
}
}  // namespace

TEST(Preintegration, ConstantRateAndAccelerationIsExact) {
  // Constant body rate w and specific force a for T seconds: dR = Exp(w T), dv = int_0^T Exp(w s) a ds,
  // dp = int_0^T int_0^s Exp(w u) a du ds. The reference integrals are evaluated by composite Simpson on 20000
  // panels (error ~ 1e-16), independently of the recursion's closed forms.
  const Vec3 w(0.4, -0.3, 0.9), a(0.7, -0.2, 9.6);
  const double T = 2.0;
  for (double dt : {0.005, 0.0123, 0.1}) {
    Preintegration pim(ImuNoiseParams{});
    const int n = int(std::round(T / dt));
    for (int k = 0; k < n; ++k) ASSERT_TRUE(pim.integrate(w, a, dt));
    const double Tn = n * dt;
    const int m = 20000;
    Vec3 dv = Vec3::Zero(), dp = Vec3::Zero();
    for (int k = 0; k <= m; ++k) {
      const double s = Tn * k / m;
      const double c = (k == 0 || k == m) ? 1.0 : (k % 2 ? 4.0 : 2.0);
      dv += c * eigenExp(w * s) * a;
      dp += c * (Tn - s) * eigenExp(w * s) * a;  // int_0^T (T - s) Exp(w s) a ds
    }
    dv *= Tn / (3.0 * m);
    dp *= Tn / (3.0 * m);
    EXPECT_NEAR(pim.deltaT(), Tn, 1e-12);
    EXPECT_LT((pim.deltaR() - eigenExp(w * Tn)).cwiseAbs().maxCoeff(), 1e-9) << "dt " << dt;
    EXPECT_LT((pim.deltaV() - dv).cwiseAbs().maxCoeff(), 1e-9) << "dt " << dt;
    EXPECT_LT((pim.deltaP() - dp).cwiseAbs().maxCoeff(), 1e-9) << "dt " << dt;
  }
}

TEST(Preintegration, PredictMatchesTheAnalyticFlight) {
  // A body spinning at constant rate while its world acceleration is constant: v(t) = v0 + a_w t; predicting
  // from node i must reproduce the state at j (same physics through the gravity-compensated increments).
  ImuNoiseParams np;
  const Vec3 g = np.gravity_world;
  const Vec3 w(0.0, 0.0, 0.5);  // yaw rate: R(t) = R0 Exp(w t)
  const Vec3 a_w(0.3, -0.1, 0.2);
  const Mat3 R0 = so3::Exp(Vec3(0.1, -0.2, 0.3));
  const Vec3 p0(1, 2, 3), v0(0.5, -0.4, 0.1);
  const double dt = 0.005;
  const int n = 200;
  Preintegration pim(np);
  for (int k = 0; k < n; ++k) {
    // The specific force changes inside each interval because R changes; the recursion holds it constant over
    // dt, so sample it at the interval's midpoint rotation (second-order accurate).
    const Mat3 Rm = R0 * so3::Exp(w * (k + 0.5) * dt);
    pim.integrate(w, Rm.transpose() * (a_w - g), dt);
  }
  const double T = n * dt;
  Pose3 Tj;
  Vec3 vj;
  pim.predict(Pose3{R0, p0}, v0, Vec6::Zero(), &Tj, &vj);
  // Midpoint sampling leaves the linear in-interval change of the specific force (|w| |a - g| ~ 5 m/s^3) out:
  // it cancels in dv to second order and adds at most dt^3/12 * 5 ~ 5e-8 m per interval to dp, 1e-5 m over 200.
  EXPECT_LT((vj - (v0 + a_w * T)).norm(), 1e-6);
  EXPECT_LT((Tj.p_body_in_world - (p0 + v0 * T + 0.5 * a_w * T * T)).norm(), 1e-5);
  EXPECT_LT(so3::Log(Tj.R_world_body.transpose() * R0 * so3::Exp(w * T)).norm(), 1e-12);
}

TEST(Preintegration, RejectsBadSamples) {
  Preintegration pim(ImuNoiseParams{});
  EXPECT_FALSE(pim.integrate(Vec3::Zero(), Vec3::Zero(), 0.0));
  EXPECT_FALSE(pim.integrate(Vec3::Zero(), Vec3::Zero(), -0.005));
  EXPECT_FALSE(pim.integrate(Vec3(NAN, 0, 0), Vec3::Zero(), 0.005));
  EXPECT_FALSE(pim.integrate(Vec3::Zero(), Vec3(0, INFINITY, 0), 0.005));
  EXPECT_FALSE(pim.integrate(Vec3::Zero(), Vec3::Zero(), NAN));
  EXPECT_EQ(pim.numSamples(), 0u);
  EXPECT_EQ(pim.deltaT(), 0.0);
  EXPECT_TRUE(pim.integrate(Vec3::Zero(), Vec3::Zero(), 0.005));
  EXPECT_EQ(pim.numSamples(), 1u);
}

TEST(Preintegration, AGapBridgedWithGapDensitiesGrowsTheCovariance) {
  // One sample held over a 1 s gap, without rotation, integrated with the gap's acceleration density s_a alone:
  // the held deviation over G gives var(dv) = s_a^2 G and var(dp) = s_a^2 G^3 / 4 per axis (Ba = [0, G, G^2/2],
  // discrete density s_a^2 / G), plus the integration sigma on dp; a gyro density s_g alone gives var(dphi) =
  // s_g^2 G. With the sensor's own densities the covariance is thousands of times smaller: a constant-sample
  // factor over a gap would be overconfident.
  ImuNoiseParams np;
  const double G = 1.0, sa = 1.0, sg = 0.3;
  Preintegration sensor(np), gap(np), gap_gyro(np);
  ASSERT_TRUE(sensor.integrate(Vec3::Zero(), Vec3(0, 0, 9.81), G));
  ASSERT_TRUE(gap.integrate(Vec3::Zero(), Vec3(0, 0, 9.81), G, 0.0, sa));
  ASSERT_TRUE(gap_gyro.integrate(Vec3::Zero(), Vec3(0, 0, 9.81), G, sg, 0.0));
  const Mat9& P = gap.covariance();
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(gap_gyro.covariance()(i, i), sg * sg * G, 1e-12);
    EXPECT_NEAR(P(3 + i, 3 + i), sa * sa * G, 1e-12);
    EXPECT_NEAR(P(6 + i, 6 + i), sa * sa * G * G * G / 4 + np.integration_sigma * np.integration_sigma * G, 1e-9);
    EXPECT_GT(P(3 + i, 3 + i), 1000.0 * sensor.covariance()(3 + i, 3 + i));
  }
  // The mean is the held sample's, whatever the densities.
  EXPECT_NEAR((gap.deltaP() - sensor.deltaP()).norm(), 0.0, 1e-15);
  EXPECT_FALSE(gap.integrate(Vec3::Zero(), Vec3::Zero(), 0.1, -1.0, 1.0));
}

TEST(Preintegration, MonteCarloCovarianceMatchesPropagation) {
  // 5000 noisy runs of a 1 s interval at 200 Hz. With 5000 samples a variance estimate has a relative standard
  // deviation of sqrt(2/5000) = 2 %, so 10 % on each standard deviation's square is a 5-sigma bound.
  ImuNoiseParams np;
  np.integration_sigma = 0.0;  // the Monte-Carlo simulates sensor noise only
  // Inflate the densities x20 so that nonlinearity, not float round-off, is what is tested.
  np.gyro_noise_density *= 20;
  np.acc_noise_density *= 20;
  const double dt = 0.005;
  const int n = 200, runs = 5000;
  const Vec3 w(0.3, -0.2, 0.5), a(0.5, 0.2, 9.81);
  Preintegration nominal(np);
  for (int k = 0; k < n; ++k) nominal.integrate(w, a, dt);
  std::mt19937_64 rng(42);
  std::normal_distribution<double> N01(0.0, 1.0);
  const double sg = np.gyro_noise_density / std::sqrt(dt), sa = np.acc_noise_density / std::sqrt(dt);
  Mat9 S = Mat9::Zero();
  for (int r = 0; r < runs; ++r) {
    Preintegration pim(np);
    for (int k = 0; k < n; ++k)
      pim.integrate(w + sg * Vec3(N01(rng), N01(rng), N01(rng)), a + sa * Vec3(N01(rng), N01(rng), N01(rng)), dt);
    Vec9 e;
    e << so3::Log(nominal.deltaR().transpose() * pim.deltaR()), pim.deltaV() - nominal.deltaV(),
        pim.deltaP() - nominal.deltaP();
    S += e * e.transpose();
  }
  S /= runs;
  const Mat9& P = nominal.covariance();
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(S(i, i) / P(i, i), 1.0, 0.10) << "diagonal " << i;
  // Correlations: an estimated correlation has standard deviation ~ (1 - rho^2) / sqrt(5000) <= 0.014.
  for (int i = 0; i < 9; ++i)
    for (int j = 0; j < i; ++j) {
      const double rs = S(i, j) / std::sqrt(S(i, i) * S(j, j));
      const double rp = P(i, j) / std::sqrt(P(i, i) * P(j, j));
      EXPECT_NEAR(rs, rp, 0.06) << "correlation " << i << "," << j;
    }
}

TEST(Preintegration, BiasJacobiansMatchReintegration) {
  ImuNoiseParams np;
  const double dt = 0.005;
  const int n = 100;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> N01(0.0, 1.0);
  std::vector<std::pair<Vec3, Vec3>> samples;
  for (int k = 0; k < n; ++k)
    samples.push_back({Vec3(0.5, -0.3, 0.8) + 0.2 * Vec3(N01(rng), N01(rng), N01(rng)),
                       Vec3(1.0, 0.5, 9.7) + 0.5 * Vec3(N01(rng), N01(rng), N01(rng))});
  Vec6 b0;
  b0 << 0.01, -0.02, 0.015, 0.1, -0.05, 0.08;
  auto run = [&](const Vec6& b) {
    Preintegration p(np, b);
    for (auto& s : samples) p.integrate(s.first, s.second, dt);
    return p;
  };
  const Preintegration base = run(b0);
  const double h = 1e-6;
  Eigen::Matrix<double, 9, 6> Jnum;
  for (int i = 0; i < 6; ++i) {
    Vec6 bp = b0, bm = b0;
    bp[i] += h;
    bm[i] -= h;
    const Preintegration pp = run(bp), pm = run(bm);
    Jnum.block<3, 1>(0, i) = (so3::Log(base.deltaR().transpose() * pp.deltaR()) -
                              so3::Log(base.deltaR().transpose() * pm.deltaR())) / (2 * h);
    Jnum.block<3, 1>(3, i) = (pp.deltaV() - pm.deltaV()) / (2 * h);
    Jnum.block<3, 1>(6, i) = (pp.deltaP() - pm.deltaP()) / (2 * h);
  }
  Eigen::Matrix<double, 9, 6> Ja = Eigen::Matrix<double, 9, 6>::Zero();
  Ja.block<3, 3>(0, 0) = base.dR_dbg();
  Ja.block<3, 3>(3, 0) = base.dV_dbg();
  Ja.block<3, 3>(3, 3) = base.dV_dba();
  Ja.block<3, 3>(6, 0) = base.dP_dbg();
  Ja.block<3, 3>(6, 3) = base.dP_dba();
  // The recursion linearises the in-interval terms to first order in w dt (~0.005 here): relative 1e-4.
  EXPECT_LT((Ja - Jnum).cwiseAbs().maxCoeff(), 1e-4 * Jnum.cwiseAbs().maxCoeff()) << "analytic\n"
                                                                                  << Ja << "\nnumerical\n"
                                                                                  << Jnum;
  // And the first-order correction predicts a re-integration with a slightly different bias.
  Vec6 db;
  db << 2e-3, -1e-3, 1.5e-3, 2e-2, 1e-2, -2e-2;
  const Preintegration moved = run(b0 + db);
  EXPECT_LT(so3::Log(moved.deltaR().transpose() * base.correctedDeltaR(b0 + db)).norm(), 1e-6);
  EXPECT_LT((moved.deltaV() - base.correctedDeltaV(b0 + db)).norm(), 1e-5);
  // Second-order remainder in the gyro bias: |db_g|^2 T^2 |a| / 2 ~ 5e-6 m for the position.
  EXPECT_LT((moved.deltaP() - base.correctedDeltaP(b0 + db)).norm(), 1e-5);
}
