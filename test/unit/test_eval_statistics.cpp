// Timing and TOA range-error statistics of eval/statistics.h on hand-computed inputs, the experiment's ATE targets
// and the sweep's job grid.
#include <gtest/gtest.h>

#include <cmath>

#include "toa_imu_localization/eval/paper_reference.h"
#include "toa_imu_localization/eval/statistics.h"
#include "toa_imu_localization/experiment/sweep.h"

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

TEST(EvalStatistics, JobGridNesting) {
  const auto jobs = pipeline::jobGrid({"a", "b"}, {2, 5}, {"paper", "refined"}, 3, 2);
  ASSERT_EQ(jobs.size(), 16u);
  EXPECT_EQ(jobs.front().name(), "a_paper_2bs_s3");
  EXPECT_EQ(jobs[1].name(), "a_paper_2bs_s4");
  EXPECT_EQ(jobs[2].name(), "a_refined_2bs_s3");
  EXPECT_EQ(jobs.back().name(), "b_refined_5bs_s4");
}
