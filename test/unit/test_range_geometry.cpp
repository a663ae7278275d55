// eval/range_geometry.h: DOP and the position offset of constant range errors, against a closed form and against
// a nonlinear least-squares fix of the perturbed ranges.
#include <gtest/gtest.h>

#include <random>

#include "toa_imu_localization/eval/range_geometry.h"

using namespace til;

TEST(RangeGeometry, SymmetricStationsCancelACommonError) {
  // Six stations on the axes, 10 m from p: H^T H = 2 I, so DOP = sqrt(1/2) on every axis, and the unit vectors sum
  // to zero, so an error common to all ranges does not move the fix. One station's error e moves it by e/2 along
  // that station's unit vector ((H^T H)^-1 u e = u e / 2).
  const Vec3 p(1, 2, 3);
  std::vector<Vec3> st;
  for (int a = 0; a < 3; ++a)
    for (double s : {-10.0, 10.0}) st.push_back(p + s * Vec3::Unit(a));
  const auto g = eval::rangeGeometry(p, st, std::vector<double>(6, 0.7));
  ASSERT_TRUE(g);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(g->dop(a), std::sqrt(0.5), 1e-12);
  EXPECT_LT(g->offset_m.norm(), 1e-12);
  std::vector<double> one(6, 0.0);
  one[5] = 0.4;  // station p + 10 z: u = (p - b) / |p - b| = -z
  const auto h = eval::rangeGeometry(p, st, one);
  ASSERT_TRUE(h);
  EXPECT_NEAR((h->offset_m - Vec3(0, 0, -0.2)).norm(), 0.0, 1e-12);
}

TEST(RangeGeometry, PredictsTheNonlinearFixForSmallErrors) {
  // Random stations and per-station errors up to 1 mm: Gauss-Newton on the exact ranges + errors, started at p,
  // ends at p + dp. The linear prediction differs by second-order terms only, relative size ~ DOP |dp| / distance
  // (DOP up to ~10 in these near-planar draws, |dp| up to ~1 cm, distances ~10 m): 1 % relative is 10x that.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-15.0, 15.0), ue(-1e-3, 1e-3), us(0.1, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const Vec3 p(u(rng) / 5, u(rng) / 5, 1.5);
    std::vector<Vec3> st;
    std::vector<double> e, s;
    for (int i = 0; i < 6; ++i) st.emplace_back(u(rng), u(rng), 3.0 + u(rng) / 5), e.push_back(ue(rng)), s.push_back(us(rng));
    const auto g = eval::rangeGeometry(p, st, e, s);
    ASSERT_TRUE(g);
    Vec3 x = p;
    for (int it = 0; it < 10; ++it) {
      Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
      Vec3 b = Vec3::Zero();
      for (size_t i = 0; i < st.size(); ++i) {
        const double meas = (p - st[i]).norm() + e[i];
        const Vec3 d = x - st[i];
        const Vec3 uv = d / d.norm();
        a += uv * uv.transpose() / (s[i] * s[i]);
        b += uv * (meas - d.norm()) / (s[i] * s[i]);
      }
      x += a.ldlt().solve(b);
    }
    EXPECT_LT((x - p - g->offset_m).norm(), 1e-2 * g->offset_m.norm()) << "trial " << trial;
    EXPECT_GT(g->offset_m.norm(), 1e-5) << "trial " << trial;  // the comparison is not between two zeros
  }
}

TEST(RangeGeometry, RefusesGeometriesThatFixNoPosition) {
  const Vec3 p(0, 0, 0);
  EXPECT_FALSE(eval::rangeGeometry(p, {Vec3(1, 0, 0), Vec3(0, 1, 0)}, {0.0, 0.0}));  // two stations
  // Three stations on a line through p: every unit vector is +-x.
  EXPECT_FALSE(eval::rangeGeometry(p, {Vec3(1, 0, 0), Vec3(-2, 0, 0), Vec3(3, 0, 0)}, {0.0, 0.0, 0.0}));
  EXPECT_FALSE(eval::rangeGeometry(p, {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)}, {0.0, 0.0, 0.0}));  // at p
  EXPECT_FALSE(eval::rangeGeometry(p, {Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1)}, {0.0, 0.0}));      // sizes
  EXPECT_FALSE(eval::rangeGeometry(p, {Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1)}, {0.0, 0.0, 0.0}, {1, 0, 1}));
  EXPECT_TRUE(eval::rangeGeometry(p, {Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1)}, {0.0, 0.0, 0.0}));
}
