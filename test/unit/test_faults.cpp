// Fault injection (sim/faults.h): the spec parser's errors, and that each fault does exactly what it says
// on a synthetic stream (gaps remove the samples inside them and no others, outliers hit the requested fraction
// within its binomial spread, outages remove only the named stations in the window, the draws are seeded).
#include <gtest/gtest.h>

#include <cmath>

#include "toa_imu_localization/sim/faults.h"
#include "toa_imu_localization/experiment/offline_run.h"

using namespace til;
using namespace til::pipeline;

namespace {
Dataset flight(double duration_s) {
  Dataset d;
  for (int i = 0; i * 0.005 <= duration_s + 1e-9; ++i) {
    ImuSample s;
    s.t_s = 100.0 + i * 0.005;
    d.imu.push_back(s);
    d.imu_stamps_ns.push_back(int64_t(std::llround(s.t_s * 1e9)));
  }
  for (int i = 0; i * 0.01 <= duration_s + 1e-9; ++i) {
    StampedPose p;
    p.t_s = 100.0 + i * 0.01;
    d.groundtruth.push_back(p);
  }
  return d;
}
std::vector<RangeMeasurement> ranges(double duration_s) {
  std::vector<RangeMeasurement> out;
  for (int k = 0; k * 0.2 <= duration_s + 1e-9; ++k)
    for (int id = 1; id <= 5; ++id) {
      RangeMeasurement r;
      r.t_s = 100.0 + k * 0.2;
      r.bs_id = id;
      r.range_m = 10.0;
      out.push_back(r);
    }
  return out;
}
}  // namespace

TEST(Faults, ParsesEveryItemAndNamesTheWrongOne) {
  const auto f = FaultSpec::parse("outliers=0.2:2:20,outage=1+2@30:40,imu_gap=50:1,imu_gap=60:2,random_imu_gaps=30:0.1:1.65,"
                                  "gt_gap=10:5,shuffle_imu=0.01,seed=7");
  EXPECT_DOUBLE_EQ(f.outlier_fraction, 0.2);
  EXPECT_EQ(f.outage_bs, (std::vector<int>{1, 2}));
  EXPECT_DOUBLE_EQ(f.outage.start_s, 30.0);
  ASSERT_EQ(f.imu_gaps.size(), 2u);
  EXPECT_DOUBLE_EQ(f.imu_gaps[1].duration_s, 2.0);
  EXPECT_EQ(f.random_imu_gaps, 30);
  EXPECT_EQ(f.seed, 7u);
  EXPECT_EQ(FaultSpec::parse(f.str()).str(), f.str());  // the text form reads back to the same spec
  EXPECT_TRUE(FaultSpec::parse("").empty());
  for (const char* bad : {"outliers=0.2:2", "outliers=1.5:2:20", "imu_gap=5", "imu_gap=5:-1", "gt_gap=a:1",
                          "outage=1@3", "speed=2", "random_imu_gaps=3:0:1", "imu_gap"}) {
    try {
      FaultSpec::parse(bad);
      ADD_FAILURE() << bad << " was accepted";
    } catch (const std::invalid_argument& e) {
      const std::string item = std::string(bad).substr(0, std::string(bad).find('=') == std::string::npos ? 3 : std::string(bad).find('='));
      EXPECT_NE(std::string(e.what()).find(item), std::string::npos) << e.what();
    }
  }
}

TEST(Faults, GapsRemoveExactlyTheSamplesInsideThem) {
  Dataset d = flight(60.0);
  const size_t imu0 = d.imu.size(), gt0 = d.groundtruth.size();
  const auto c = applyToDataset(FaultSpec::parse("imu_gap=10:1,gt_gap=20:5"), 100.0, &d);
  // 1 s at 200 Hz and 5 s at 100 Hz (the window is half-open; the boundary sample at its end stays).
  EXPECT_EQ(c.imu_removed, 200u);
  EXPECT_EQ(c.gt_removed, 500u);
  EXPECT_EQ(d.imu.size(), imu0 - 200);
  EXPECT_EQ(d.groundtruth.size(), gt0 - 500);
  ASSERT_EQ(d.imu_stamps_ns.size(), d.imu.size());
  for (size_t i = 0; i < d.imu.size(); ++i) {
    EXPECT_FALSE(d.imu[i].t_s >= 110.0 && d.imu[i].t_s < 111.0 - 1e-9);
    EXPECT_EQ(d.imu_stamps_ns[i], int64_t(std::llround(d.imu[i].t_s * 1e9)));  // stamps stay with their samples
  }
  double widest = 0;
  for (size_t i = 1; i < d.imu.size(); ++i) widest = std::max(widest, d.imu[i].t_s - d.imu[i - 1].t_s);
  EXPECT_NEAR(widest, 1.005, 1e-6);
}

TEST(Faults, RandomGapsAndShufflesAreSeeded) {
  Dataset a = flight(120.0), b = flight(120.0), c = flight(120.0);
  const auto spec = FaultSpec::parse("random_imu_gaps=30:0.1:1.65,shuffle_imu=0.01,seed=3");
  const auto ca = applyToDataset(spec, 100.0, &a), cb = applyToDataset(spec, 100.0, &b);
  const auto cc = applyToDataset(FaultSpec::parse("random_imu_gaps=30:0.1:1.65,shuffle_imu=0.01,seed=4"), 100.0, &c);
  ASSERT_EQ(ca.imu_gaps.size(), 30u);
  EXPECT_EQ(ca.imu_removed, cb.imu_removed);
  EXPECT_NE(ca.imu_removed, cc.imu_removed);
  for (const auto& g : ca.imu_gaps) {
    EXPECT_GE(g.duration_s, 0.1);
    EXPECT_LE(g.duration_s, 1.65);
    EXPECT_GE(g.start_s, 0.0);
    EXPECT_LE(g.start_s + g.duration_s, 120.0);
  }
  // 1 % of the pairs left after the gaps: 24,000 samples less ~5,200 in 30 gaps of 0.875 s on average, ~9,300
  // pairs, 93 expected with a binomial std of 9.6; 60..125 is a band of over 3 sigma.
  EXPECT_GT(ca.imu_swapped, 60u);
  EXPECT_LT(ca.imu_swapped, 125u);
  size_t disorder = 0;
  for (size_t i = 1; i < a.imu.size(); ++i) disorder += a.imu[i].t_s < a.imu[i - 1].t_s;
  EXPECT_EQ(disorder, ca.imu_swapped);
}

TEST(Faults, DroppedImuSamplesAreRandomSeededAndCounted) {
  Dataset a = flight(60.0), b = flight(60.0);
  const size_t n0 = a.imu.size();
  const auto ca = applyToDataset(FaultSpec::parse("drop_imu=0.5,seed=2"), 100.0, &a);
  const auto cb = applyToDataset(FaultSpec::parse("drop_imu=0.5,seed=2"), 100.0, &b);
  EXPECT_EQ(ca.imu_removed, cb.imu_removed);
  EXPECT_EQ(a.imu.size(), n0 - ca.imu_removed);
  // 59 s at 200 Hz after the first second: 11,800 draws at p = 0.5, binomial std 54; +-300 is over 5 sigma.
  EXPECT_NEAR(double(ca.imu_removed), 5900.0, 300.0);
  ASSERT_EQ(a.imu_stamps_ns.size(), a.imu.size());
  for (size_t i = 1; i < a.imu.size(); ++i) {
    EXPECT_GT(a.imu[i].t_s, a.imu[i - 1].t_s);  // the order stays
    if (a.imu[i].t_s <= 101.0) {  // the first second kept
      EXPECT_NEAR(a.imu[i].t_s - a.imu[i - 1].t_s, 0.005, 1e-9);
    }
  }
  EXPECT_EQ(FaultSpec::parse("drop_imu=0.25").str(), "drop_imu=0.25,seed=1");
  EXPECT_THROW(FaultSpec::parse("drop_imu=1"), std::invalid_argument);
}

TEST(Faults, OutliersAndOutagesOnRanges) {
  auto rs = ranges(100.0);
  const size_t n = rs.size();
  FaultCounts c;
  applyToRanges(FaultSpec::parse("outliers=0.2:2:20,outage=1+2@30:40"), 100.0, &rs, &c);
  // BS1 and BS2 have 200 epochs each in [30, 70) s at 5 Hz.
  EXPECT_EQ(c.ranges_outage, 400u);
  EXPECT_EQ(rs.size(), n - 400);
  for (const auto& r : rs) EXPECT_FALSE((r.bs_id == 1 || r.bs_id == 2) && r.t_s >= 130.0 && r.t_s < 170.0 - 1e-9);
  size_t hit = 0;
  for (const auto& r : rs)
    if (r.range_m != 10.0) {
      ++hit;
      EXPECT_GE(r.range_m, 12.0);
      EXPECT_LE(r.range_m, 30.0);
    }
  EXPECT_EQ(hit, c.ranges_outlier);
  // 20 % of ~2,100 ranges: binomial std ~18, so +-60 is over 3 sigma.
  const double expected = 0.2 * double(rs.size());
  EXPECT_NEAR(double(hit), expected, 60.0);
}

// The generator node applies the range faults one epoch at a time (RangeFaults); that must draw exactly what
// applyToRanges draws on the whole series, or a ROS fault row would not be the offline row's faults.
TEST(Faults, EpochByEpochEqualsWholeSeries) {
  const FaultSpec spec = FaultSpec::parse("outliers=0.2:2:20,outage=1+2@30:40,seed=3");
  auto whole = ranges(100.0);
  FaultCounts cw, ce;
  applyToRanges(spec, 100.0, &whole, &cw);
  RangeFaults rf(spec, 100.0);
  std::vector<RangeMeasurement> pieces;
  const auto all = ranges(100.0);
  for (size_t i = 0; i < all.size(); i += 5) {
    std::vector<RangeMeasurement> epoch(all.begin() + i, all.begin() + i + 5);
    rf.apply(&epoch, &ce);
    pieces.insert(pieces.end(), epoch.begin(), epoch.end());
  }
  ASSERT_EQ(pieces.size(), whole.size());
  for (size_t i = 0; i < whole.size(); ++i) {
    EXPECT_EQ(pieces[i].bs_id, whole[i].bs_id);
    EXPECT_EQ(pieces[i].range_m, whole[i].range_m);
  }
  EXPECT_EQ(ce.ranges_outlier, cw.ranges_outlier);
  EXPECT_EQ(ce.ranges_outage, cw.ranges_outage);
  EXPECT_GT(cw.ranges_outlier, 0u);
}

// A ground-truth gap gives no ranges offline, whatever the source does across the hole (the signal layer
// interpolates over it): rangesFor drops and counts every epoch whose bracketing poses are > max_gt_gap_s apart.
TEST(Faults, GroundTruthGapGivesNoRangesAndIsCounted) {
  Dataset d = flight(30.0);
  const auto c = applyToDataset(FaultSpec::parse("gt_gap=10:5"), 100.0, &d);
  EXPECT_EQ(c.gt_removed, 500u);
  const RangeSource everywhere = [](const Trajectory&, const std::vector<double>& epochs,
                                    const std::vector<StationConfig>&) {
    std::vector<RangeMeasurement> out;
    for (double t : epochs) {
      RangeMeasurement r;
      r.t_s = t;
      r.bs_id = 1;
      r.range_m = 5.0;
      out.push_back(r);
    }
    return out;
  };
  OfflineOptions opt;
  size_t skipped = 0;
  const auto rs = rangesFor(d, opt, everywhere, {}, &skipped);
  // The poses in [110, 115) are gone, so every 5 Hz epoch between 109.99 and 115.00 is bracketed by poses 5.01 s
  // apart: 110.0 .. 114.8, 25 epochs.
  EXPECT_EQ(skipped, 25u);
  for (const auto& r : rs) EXPECT_FALSE(r.t_s > 109.99 + 1e-9 && r.t_s < 115.0 - 1e-9) << r.t_s;
  EXPECT_EQ(rs.size(), size_t(30 * 5) - 25);  // epochs 100.0 .. 129.8 (the last pose, 130.0, is no epoch)
}
