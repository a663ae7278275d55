// The graph estimator (estimation/estimator.h) behind the epoch grid: what reaches it after the grid's input checks,
// epochs across an IMU gap, a late range attached to its node, an epoch out of sequence, and its parameter checks.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

#include "helpers/stations.h"
#include "toa_imu_localization/estimation/estimator.h"
#include "toa_imu_localization/input/epoch_sequencer.h"

using namespace til;
using til::pipeline::Estimator;
using til::pipeline::EstimatorParams;
using til::pipeline::NodeUpdate;

TEST(Estimator, TakesTheSequencersEpochsLateRangesAndChecksItsParameters) {
  // The checks are the sequencer's (one input path for every estimator); the graph takes what it emits.
  EstimatorParams p;
  p.base_stations = til::testing::paperPositions(3);
  Estimator est(p);
  til::pipeline::EpochSequencer grid(p.grid());
  RangeMeasurement r;
  r.t_s = 0.0;
  r.bs_id = 1;
  r.range_m = 5.0;
  r.sigma_m = 0.2;
  EXPECT_FALSE(grid.addRange(r));  // before any IMU sample
  EXPECT_EQ(grid.rejected().count("range_before_imu"), 1u);
  ImuSample s;
  s.t_s = 0.0;
  s.acc_mps2 = Vec3(0, 0, kGravity);
  grid.addImu(s);
  EXPECT_FALSE(grid.addRange(r));  // IMU, but not started
  EXPECT_EQ(grid.rejected().count("range_before_start"), 1u);
  NavState x0;
  est.initialize(x0);
  grid.start(0.0);
  s.t_s = 0.005;
  grid.addImu(s);
  grid.addImu(s);  // duplicated stamp
  s.t_s = 0.004;
  grid.addImu(s);  // out of order
  s.t_s = 0.010;
  s.gyro_radps.x() = NAN;
  grid.addImu(s);  // NaN
  s.gyro_radps.x() = 0.0;
  s.acc_mps2.z() = 1e30;
  grid.addImu(s);  // finite, but no sensor measures 1e29 g: it would overflow the preintegration
  s.acc_mps2.z() = kGravity;
  EXPECT_EQ(grid.rejected().count("imu_not_increasing"), 2u);
  EXPECT_EQ(grid.rejected().count("imu_nonfinite"), 1u);
  EXPECT_EQ(grid.rejected().count("imu_implausible"), 1u);
  r.t_s = 0.1;
  RangeMeasurement bad = r;
  bad.bs_id = 9;
  EXPECT_FALSE(grid.addRange(bad));
  bad = r;
  bad.range_m = NAN;
  EXPECT_FALSE(grid.addRange(bad));
  bad = r;
  bad.range_m = -1.0;
  EXPECT_FALSE(grid.addRange(bad));
  bad = r;
  bad.t_s = 0.15;  // halfway between nodes
  EXPECT_FALSE(grid.addRange(bad));
  bad = r;
  bad.t_s = 1.16e37;  // finite, but its node index fits no integer (a fuzzer's finding)
  EXPECT_FALSE(grid.addRange(bad));
  EXPECT_EQ(grid.rejected().count("range_implausible"), 1u);
  EXPECT_TRUE(grid.addRange(r));
  EXPECT_EQ(grid.rejected().count("range_unknown_bs"), 1u);
  EXPECT_EQ(grid.rejected().count("range_nonfinite"), 1u);
  EXPECT_EQ(grid.rejected().count("range_negative"), 1u);
  EXPECT_EQ(grid.rejected().count("range_off_node_grid"), 1u);
  // A gap: counted, bridged, and the graph goes on.
  s.gyro_radps.setZero();
  s.t_s = 0.5;
  const auto eps = grid.addImu(s);
  EXPECT_EQ(grid.rejected().count("imu_gap"), 1u);
  ASSERT_EQ(eps.size(), 5u);  // nodes at 0.1 ... 0.5
  EXPECT_EQ(eps[0].ranges.size(), 1u);
  EXPECT_NEAR(eps[0].ranges[0].sigma_m, 0.2, 0.0);
  std::vector<NodeUpdate> ups;
  for (const auto& e : eps) ups.push_back(est.addEpoch(e));
  EXPECT_EQ(ups[0].num_ranges, 1u);
  EXPECT_EQ(est.numNodes(), 6u);
  // A range for an existing node comes with the next epoch as a late range and is attached to its node.
  r.t_s = 0.2;
  EXPECT_TRUE(grid.addRange(r));
  s.t_s = 0.6;
  const auto next = grid.addImu(s);
  ASSERT_EQ(next.size(), 1u);
  ASSERT_EQ(next[0].late.size(), 1u);
  EXPECT_EQ(next[0].late[0].first, 2u);
  est.addEpoch(next[0]);
  EXPECT_EQ(est.attachedRanges().back().first, 2u);
  EXPECT_THROW(est.addEpoch(next[0]), std::logic_error);  // an epoch out of sequence
  // The defaults name no base station (they come from a deployment file): invalid until the stations are filled in.
  EXPECT_FALSE(EstimatorParams{}.validate().empty());
  EstimatorParams okp;
  okp.base_stations = til::testing::paperPositions();
  EXPECT_TRUE(okp.validate().empty());
  EstimatorParams badp = okp;
  badp.node_rate_hz = -1;
  badp.bs_prior_sigma_m = 0;
  EXPECT_GE(badp.validate().size(), 2u);
  EXPECT_THROW(Estimator{badp}, std::invalid_argument);
}
