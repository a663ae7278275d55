// baseline::fixPosition, the self-initialisation's position from ranges: TOA and TDOA fixes from noisy ranges with
// outliers, a tag near the plane of the low stations (where a TDOA cost has a branch above the room), and a
// failure, not a wrong position, for disagreeing or too few measurements.
#include <gtest/gtest.h>

#include <random>

#include "toa_imu_localization/estimation/range_fix.h"

using namespace til;
using namespace til::baseline;

namespace {

// Eight stations at two heights near the corners of an 8 x 8 m room (the UTIL layout: four low, four high).
std::map<int, Vec3> room() {
  return {{1, {-3.0, -4.0, 0.2}}, {2, {-3.2, 3.8, 2.9}}, {3, {3.7, 3.7, 0.2}}, {4, {4.1, -4.3, 3.2}},
          {5, {-3.0, -4.4, 3.0}}, {6, {3.9, -3.8, 0.2}}, {7, {4.1, 3.9, 3.1}}, {8, {-3.2, 3.3, 0.2}}};
}

std::vector<RangeMeasurement> ranges(const Vec3& p, bool tdoa, double sigma, double outlier_rate, int n,
                                     std::uint64_t seed) {
  const auto bs = room();
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<RangeMeasurement> out;
  for (int i = 0; i < n; ++i) {
    const int a = 1 + i % 8, b = 1 + (i + 1) % 8;  // consecutive pairs, as the UTIL TDOA2 flights
    RangeMeasurement r;
    r.sigma_m = sigma;
    r.bs_id = b;
    if (tdoa) {
      r.type = MeasurementType::kTdoa;
      r.ref_bs_id = a;
      r.range_m = (p - bs.at(b)).norm() - (p - bs.at(a)).norm();
    } else {
      r.range_m = (p - bs.at(b)).norm();
    }
    r.range_m += noise(rng);
    if (u(rng) < outlier_rate) r.range_m += 1.0 + 3.0 * u(rng);  // NLOS: late by 1-4 m
    out.push_back(r);
  }
  return out;
}

}  // namespace

TEST(RangeFix, ToaWithOutliers) {
  const Vec3 p(1.0, -0.5, 1.4);
  const auto f = fixPosition(ranges(p, false, 0.1, 0.15, 200, 1), room());
  ASSERT_TRUE(f.ok) << f.problem;
  // 200 ranges of 0.1 m: the position std is a few cm (the fix's own covariance says so); 15 % outliers of
  // 1-4 m must not pull it by more than that.
  EXPECT_LT((f.p - p).norm(), 0.05);
  EXPECT_LT(std::sqrt(f.covariance.trace()), 0.1);
  EXPECT_GT(f.inliers, 150u);
}

TEST(RangeFix, TdoaOnTheFloorBelowTheLowStations) {
  // A vehicle on the floor: the antenna 0.1 m up, under the low stations' plane.
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    const Vec3 p(1.5, 0.0, 0.1);
    const auto f = fixPosition(ranges(p, true, 0.2, 0.1, 200, seed), room());
    ASSERT_TRUE(f.ok) << f.problem;
    EXPECT_LT((f.p - p).norm(), 0.25) << "seed " << seed << ": fix " << f.p.transpose();
  }
}

TEST(RangeFix, FarBranchOutsideTheRoomIsNotTaken) {
  // With the box bound off the TDOA cost's far branch can win; with it every solution lies in the room + 1 m.
  RangeFixParams p;
  const auto f = fixPosition(ranges(Vec3(0.5, 0.5, 0.05), true, 0.2, 0.3, 150, 7), room(), p);
  if (f.ok) {
    EXPECT_GT(f.p.z(), -0.8 - 1e-9);
    EXPECT_LT(f.p.z(), 3.2 + 1.0 + 1e-9);
  }
}

TEST(RangeFix, DisagreeingRangesAreAFailureNotAPosition) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-4.0, 4.0);
  auto rs = ranges(Vec3(0, 0, 1), true, 0.2, 0.0, 200, 3);
  for (auto& r : rs) r.range_m = u(rng);  // nothing consistent
  const auto f = fixPosition(rs, room());
  EXPECT_FALSE(f.ok);
  EXPECT_FALSE(f.problem.empty());
}

TEST(RangeFix, TooFewStations) {
  auto rs = ranges(Vec3(0, 0, 1), false, 0.1, 0.0, 3, 1);  // stations 2, 3, 4 only
  const auto f = fixPosition(rs, room());
  EXPECT_FALSE(f.ok);
  EXPECT_NE(f.problem.find("stations"), std::string::npos) << f.problem;
  // Unknown stations and non-finite ranges are ignored, not used.
  RangeMeasurement bad;
  bad.bs_id = 99;
  bad.range_m = 1.0;
  bad.sigma_m = 0.1;
  rs.push_back(bad);
  rs.push_back(rs.front());
  rs.back().range_m = NAN;
  EXPECT_EQ(fixPosition(rs, room()).used, 3u);
}

TEST(RangeFix, AMovedStationIsFoundAndLeftOut) {
  // Station 4's survey is 1.5 m off (it was moved): the fix of all the others contradicts its ranges; leaving it
  // out explains the rest; leaving out any other station does not.
  const Vec3 p(1.5, 0.0, 0.1);
  auto stations = room();
  const auto rs = ranges(p, true, 0.2, 0.0, 200, 11);  // generated with the true station positions
  stations[4].x() += 1.5;                                // the estimator's survey
  const auto all = fixPosition(rs, stations);
  RangeFix without;
  const int faulty = findFaultyStation(rs, stations, all, &without);
  EXPECT_EQ(faulty, 4);
  ASSERT_TRUE(without.ok) << without.problem;
  EXPECT_LT((without.p - p).norm(), 0.25);
  // A consistent set has no faulty station.
  const auto good = fixPosition(rs, room());
  EXPECT_EQ(findFaultyStation(rs, room(), good, &without), 0);
}

TEST(RangeFix, ResidualOfEachKind) {
  const std::map<int, Vec3> bs{{1, Vec3(0, 0, 0)}, {2, Vec3(3, 0, 0)}};
  const Vec3 p(0, 4, 0);  // 4 m from station 1, 5 m from station 2
  RangeMeasurement r;
  r.sigma_m = 0.1;
  r.bs_id = 2;
  r.range_m = 5.25;
  EXPECT_NEAR(rangeResidual(r, bs, p), 0.25, 1e-12);  // TOA: measured minus predicted
  r.type = MeasurementType::kTdoa;
  r.ref_bs_id = 1;
  r.range_m = 0.5;
  EXPECT_NEAR(rangeResidual(r, bs, p), 0.5 - (5.0 - 4.0), 1e-12);  // |p - station| - |p - reference|
  r.ref_bs_id = 7;  // unknown station
  EXPECT_TRUE(std::isnan(rangeResidual(r, bs, p)));
  r.ref_bs_id = 1;
  r.type = MeasurementType::kPseudorange;
  EXPECT_TRUE(std::isnan(rangeResidual(r, bs, p)));
}
