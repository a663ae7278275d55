// Timing and TOA range-error statistics of eval/statistics.h on hand-computed inputs, the experiment's ATE targets
// and the station-count independence of the radio layer's draws that a paper cell relies on.
#include <gtest/gtest.h>

#include <cmath>

#include "toa_imu_localization/eval/paper_reference.h"
#include "toa_imu_localization/eval/statistics.h"
#include "toa_imu_localization/common/deployment.h"
#include "toa_imu_localization/experiment/offline_run.h"

using namespace til;

TEST(EvalStatistics, TimingOfOddAndEvenCounts) {
  // 1..20 ms shuffled: mean 10.5, median of an even count = mean of 10 and 11, p95 = the 19th smallest (ceil(19)).
  std::vector<double> v;
  for (int i = 20; i >= 1; --i) v.push_back(double(i));
  const auto s = eval::timingStats(v);
  EXPECT_EQ(s.count, 20u);
  EXPECT_DOUBLE_EQ(s.sum_s, 0.21);
  EXPECT_DOUBLE_EQ(s.mean_ms, 10.5);
  EXPECT_DOUBLE_EQ(s.median_ms, 10.5);
  EXPECT_DOUBLE_EQ(s.p95_ms, 19.0);
  EXPECT_DOUBLE_EQ(s.max_ms, 20.0);
  const auto o = eval::timingStats({3.0, 1.0, 2.0});
  EXPECT_DOUBLE_EQ(o.median_ms, 2.0);
  EXPECT_DOUBLE_EQ(o.p95_ms, 3.0);  // ceil(2.85) = 3rd smallest
  const auto e = eval::timingStats({});
  EXPECT_EQ(e.count, 0u);
  EXPECT_TRUE(std::isnan(e.mean_ms) && std::isnan(e.median_ms) && std::isnan(e.max_ms));
}

TEST(EvalStatistics, ToaErrorsPerStation) {
  std::vector<RangeMeasurement> r;
  auto add = [&](int bs, double err, bool detected = true) {
    RangeMeasurement m;
    m.bs_id = bs;
    m.true_range_m = 10.0;
    m.range_m = 10.0 + err;
    m.detected = detected;
    r.push_back(m);
  };
  add(1, 0.1), add(1, -0.1), add(1, 0.3);  // mean 0.1, sample std sqrt((0 + 0.04 + 0.04) / 2) = 0.2
  add(2, 5.0, false);                      // missed
  add(7, 1.0);                             // outside BS1..BS2: ignored
  const auto s = eval::toaStats(r, 2);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].bs_id, 1);
  EXPECT_EQ(s[0].count, 3u);
  EXPECT_NEAR(s[0].mean, 0.1, 1e-12);  // sums of O(1) numbers: a few ulps
  EXPECT_NEAR(s[0].std, 0.2, 1e-12);
  EXPECT_NEAR(s[0].max_abs, 0.3, 1e-12);
  EXPECT_EQ(s[1].count, 0u);
  EXPECT_EQ(s[1].missed, 1u);
  EXPECT_TRUE(std::isnan(s[1].mean));
}

TEST(EvalStatistics, TargetsOfTheExperiment) {
  EXPECT_DOUBLE_EQ(eval::paper::targetAte("mmmagic_indoor_los", "paper", 5), 0.1312);  // Table III
  EXPECT_DOUBLE_EQ(eval::paper::targetAte("mmmagic_indoor_los", "refined", 5), 0.05);
  EXPECT_TRUE(std::isnan(eval::paper::targetAte("mmmagic_indoor_los", "refined", 4)));
  EXPECT_TRUE(std::isnan(eval::paper::targetAte("nowhere", "paper", 5)));
}

// A paper cell (experiment/paper_cell.h) generates the ranges once for its largest BS count and gives each smaller
// count its stations' share: valid only if a station's draws do not depend on how many others are simulated. Every
// scenario and both detection modes, compared to the last bit on 3 s of a moving receiver.
TEST(EvalStatistics, StationRangesDoNotDependOnTheStationCount) {
  Trajectory gt;
  for (int i = 0; i <= 300; ++i) {
    StampedPose p;
    p.t_s = 0.01 * i;
    p.p_body_in_world = Vec3(0.5 * p.t_s, 0.2 * std::sin(p.t_s), 1.0 + 0.1 * p.t_s);
    gt.push_back(p);
  }
  std::vector<double> epochs;
  for (int i = 1; i < 15; ++i) epochs.push_back(0.2 * i);
  const auto five = loadStations(TIL_DEFAULT_BS_FILE, 5), three = loadStations(TIL_DEFAULT_BS_FILE, 3);
  for (const std::string scenario : {"quadriga_industrial_los", "3gpp_38901_indoor_los", "mmmagic_indoor_los"})
    for (const std::string mode : {"paper", "refined"}) {
      const auto source = pipeline::toaRangeSource(std::string(TIL_SOURCE_DIR) + "/config/scenarios", scenario, mode, 7);
      const auto all = source(gt, epochs, five), some = source(gt, epochs, three);
      std::vector<RangeMeasurement> share;
      for (const auto& r : all)
        if (r.bs_id <= 3) share.push_back(r);
      ASSERT_EQ(share.size(), some.size()) << scenario << " " << mode;
      ASSERT_GT(some.size(), 30u);
      for (size_t i = 0; i < some.size(); ++i) {
        EXPECT_EQ(share[i].bs_id, some[i].bs_id);
        EXPECT_EQ(share[i].t_s, some[i].t_s);
        // Bit for bit (NaN for an epoch without detection on both sides).
        EXPECT_TRUE(share[i].range_m == some[i].range_m || (std::isnan(share[i].range_m) && std::isnan(some[i].range_m)))
            << scenario << " " << mode << " range " << i << ": " << share[i].range_m << " vs " << some[i].range_m;
        EXPECT_EQ(share[i].sigma_m, some[i].sigma_m);
        EXPECT_EQ(share[i].detected, some[i].detected);
      }
    }
}
