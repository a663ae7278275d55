// pipeline::IntegrityMonitor: consistent innovations keep ok; an estimate that has drifted off (most innovations
// outliers) is degraded at once and lost after lost_after_s; one inconsistent station (a moved anchor) is named
// while the rest stay consistent; no ranges for a window is degraded; and the summary's times and alarms.
#include <gtest/gtest.h>

#include <random>

#include "toa_imu_localization/pipeline/integrity.h"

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
