// pipeline::IntegrityMonitor: consistent innovations keep ok; an estimate that has drifted off (most innovations
// outliers) is degraded at once and lost after lost_after_s; one inconsistent station (a moved anchor) is named
// while the rest stay consistent; no ranges for a window is degraded; the summary's times and alarms; and when a
// finished run is no result (noResultReason).
#include <gtest/gtest.h>

#include <random>

#include <cmath>

#include "toa_imu_localization/estimation/integrity.h"
#include "toa_imu_localization/experiment/offline_tool.h"

using namespace til;
using namespace til::pipeline;

namespace {

// One epoch's innovations: TDOA pairs (i, i + 1) of 8 stations, z ~ N(0, 1), plus offset on those involving bad_station.
std::vector<RangeInnovation> epoch(std::mt19937_64& rng, double offset_all, int bad_station = 0, double bad_z = 0.0) {
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<RangeInnovation> out;
  for (int i = 1; i <= 8; ++i) {
    RangeInnovation in;
    in.bs_id = 1 + i % 8;
    in.ref_bs_id = i;
    in.z = n(rng) + offset_all;
    if (bad_station && (in.bs_id == bad_station || in.ref_bs_id == bad_station)) in.z += bad_z;
    out.push_back(in);
  }
  return out;
}

}  // namespace

TEST(Integrity, ConsistentThenDriftedOff) {
  IntegrityMonitor m;
  std::mt19937_64 rng(1);
  std::vector<IntegrityRow> rows;
  double t = 0.0;
  for (; t < 10.0; t += 0.02) {
    m.add(t, epoch(rng, 0.0));
    rows.push_back({t, m.state(), m.statistic()});
    EXPECT_EQ(m.state(), IntegrityState::kOk) << "t=" << t << ": " << m.reason();
  }
  // Off by 8 sigma: every innovation an outlier. Degraded within the window (1 s), lost 2 s after the fraction
  // passed lost_fraction.
  double t_degraded = -1.0, t_lost = -1.0;
  for (; t < 15.0; t += 0.02) {
    m.add(t, epoch(rng, 8.0));
    rows.push_back({t, m.state(), m.statistic()});
    if (t_degraded < 0 && m.state() != IntegrityState::kOk) t_degraded = t;
    if (t_lost < 0 && m.state() == IntegrityState::kLost) t_lost = t;
  }
  EXPECT_GT(t_degraded, 10.0);
  EXPECT_LT(t_degraded, 10.5);
  EXPECT_GT(t_lost, 11.9);
  EXPECT_LT(t_lost, 13.0);
  const auto s = summarizeIntegrity(rows, 15.0);
  EXPECT_NEAR(s.time_s.at("ok"), t_degraded, 0.03);
  EXPECT_EQ(s.alarms, 1u);
  EXPECT_EQ(s.final_state, "lost");
  EXPECT_TRUE(s.ever_ok);
  m.clear();
  EXPECT_EQ(m.state(), IntegrityState::kOk);
}

TEST(Integrity, OneInconsistentStationIsNamed) {
  IntegrityMonitor m;
  std::mt19937_64 rng(2);
  bool named = false;
  double t = 0.0;
  for (; t < 5.0; t += 0.02) {
    m.add(t, epoch(rng, 0.0, 3, 10.0));  // station 3's pairs 10 sigma off: a moved anchor
    if (m.state() == IntegrityState::kDegraded && m.suspects() == std::vector<int>{3}) named = true;
  }
  EXPECT_TRUE(named) << m.reason();
  EXPECT_NE(m.reason().find("station 3"), std::string::npos) << m.reason();
  EXPECT_NE(m.state(), IntegrityState::kLost);  // 2 of 8 pairs bad: the estimate is not lost
}

// Left out of the estimator, the station's innovations no longer judge the estimate: forgotten, the rest (all
// consistent) are ok at the next update. A flagged station is named (suspects) but is not inconsistent by its
// own innovations.
TEST(Integrity, AStationForgottenNoLongerDegrades) {
  IntegrityMonitor m;
  std::mt19937_64 rng(5);
  double t = 0.0;
  for (; t < 5.0; t += 0.02) m.add(t, epoch(rng, 0.0, 3, 10.0));
  ASSERT_EQ(m.inconsistent(), std::vector<int>{3});
  // 2 of the 8 pairs involve station 3 and are all outliers; the other 6 are N(0, 1): 0.3 % beyond 3 sigma.
  EXPECT_GT(m.statistic(), 0.2);
  EXPECT_LT(m.statisticWithout(3), 0.05);
  EXPECT_GT(m.statisticWithout(5), 0.2);  // station 5's pairs are consistent: leaving them aside changes little
  m.forget(3);
  EXPECT_TRUE(m.suspects().empty());
  // Its pairs no longer arrive (the estimator does not get them): the others' innovations only.
  std::vector<RangeInnovation> rest;
  for (const auto& in : epoch(rng, 0.0))
    if (in.bs_id != 3 && in.ref_bs_id != 3) rest.push_back(in);
  EXPECT_EQ(m.add(t, rest), IntegrityState::kOk) << m.reason();
  m.flagStations({5}, t + 3.0, "station 5 left out");
  m.add(t + 0.02, rest);
  EXPECT_EQ(m.state(), IntegrityState::kDegraded);
  EXPECT_EQ(m.suspects(), std::vector<int>{5});
  EXPECT_TRUE(m.inconsistent().empty());
}

TEST(Integrity, NoRangesIsDegraded) {
  IntegrityMonitor m;
  std::mt19937_64 rng(3);
  for (double t = 0.0; t < 2.0; t += 0.02) m.add(t, epoch(rng, 0.0));
  EXPECT_EQ(m.state(), IntegrityState::kOk);
  for (double t = 2.0; t < 3.5; t += 0.02) m.add(t, {});
  EXPECT_EQ(m.state(), IntegrityState::kDegraded);
  EXPECT_NE(m.reason().find("no ranges"), std::string::npos) << m.reason();
}

TEST(Integrity, BadParametersAreRefused) {
  IntegrityParams p;
  p.degraded_fraction = 0.9;
  p.lost_fraction = 0.5;
  EXPECT_THROW(IntegrityMonitor{p}, std::invalid_argument);
}

TEST(StationExclusion, TakenBackOnlyOnceItsMeasurementsAgreeForAWindow) {
  IntegrityParams p;  // station_window_s 3 s, station_min 15, outlier_z 3
  StationExclusion x(p);
  x.exclude(4, 10.0);
  RangeMeasurement r;
  r.bs_id = 5;
  r.ref_bs_id = 4;
  r.type = MeasurementType::kTdoa;
  EXPECT_TRUE(x.involves(r));  // either end of a TDOA
  r.ref_bs_id = 3;
  EXPECT_FALSE(x.involves(r));
  std::mt19937_64 rng(4);
  std::normal_distribution<double> n(0.0, 1.0);
  // Still 5 sigma off (the moved anchor): never taken back.
  double t = 10.0;
  for (; t < 16.0; t += 0.02) {
    x.addResidual(4, t, 5.0 + n(rng));
    EXPECT_TRUE(x.readmit(t).empty()) << "t=" << t;
  }
  // Consistent from t = 16 s: taken back once the window holds under a quarter of outliers, not before.
  double back = -1.0;
  for (; t < 22.0 && back < 0; t += 0.02) {
    x.addResidual(4, t, n(rng));
    if (!x.readmit(t).empty()) back = t;
  }
  EXPECT_GT(back, 16.0 + 0.75 * 3.0 - 0.1);  // three quarters of the 3 s window must have turned consistent
  EXPECT_LT(back, 19.1);
  EXPECT_FALSE(x.excluded(4));
  // Consistent from the start, but out for less than a window: kept out until the window has passed.
  x.exclude(2, 30.0);
  for (t = 30.0; t < 32.9; t += 0.02) {
    x.addResidual(2, t, n(rng));
    EXPECT_TRUE(x.readmit(t).empty()) << "t=" << t;
  }
}

TEST(NoResult, ADivergedLostOrUntrustedRunIsNoResultWhateverTool) {
  // noResultReason is the one rule of offline_run's exit code and of each paper_cell run: a run on 100 poses within
  // 10 cm of the truth with 10 range factors is a result; the same with one pose at 1e150 m, or a NaN (a diverged
  // estimate), or whose integrity is lost at the end, or never ok, or an estimator that failed once, is none.
  Trajectory gt, est;
  for (int i = 0; i < 100; ++i) {
    StampedPose p;
    p.t_s = 0.05 * i;
    p.p_body_in_world = Vec3(0.1 * i, 0.0, 1.0);
    gt.push_back(p);
    p.p_body_in_world += Vec3(0.0, 0.1, 0.0);
    est.push_back(p);
  }
  RunRecord r;
  r.estimator = "graph";
  r.smoothed = est;
  r.update_ms.assign(100, 0.1);
  r.num_range_factors = 10;
  r.integrity = {{0.0, IntegrityState::kOk, 0.0}, {4.0, IntegrityState::kDegraded, 0.5}};
  const eval::AssociationOptions ao;
  EXPECT_EQ(noResultReason(r, gt, ao), "");
  RunRecord far = r;
  far.smoothed[50].p_body_in_world.x() = 1e150;
  EXPECT_NE(noResultReason(far, gt, ao).find("graph diverged"), std::string::npos);
  RunRecord nan = r;
  nan.smoothed[50].p_body_in_world.x() = std::nan("");
  EXPECT_NE(noResultReason(nan, gt, ao).find("graph diverged"), std::string::npos);
  RunRecord lost = r;
  lost.integrity.push_back({4.5, IntegrityState::kLost, 0.9});
  EXPECT_NE(noResultReason(lost, gt, ao).find("lost at the end"), std::string::npos);
  RunRecord never = r;
  never.integrity = {{0.0, IntegrityState::kDegraded, 0.5}};
  EXPECT_NE(noResultReason(never, gt, ao).find("never trusted"), std::string::npos);
  RunRecord failed = r;
  failed.extra["errors"] = 1.0;
  EXPECT_NE(noResultReason(failed, gt, ao).find("failed 1 time(s)"), std::string::npos);
  // Without ground truth only the estimator's own verdicts count.
  EXPECT_EQ(noResultReason(far, Trajectory{}, ao), "");
  EXPECT_NE(noResultReason(lost, Trajectory{}, ao).find("lost at the end"), std::string::npos);
}
