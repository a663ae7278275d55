// The one input path (pipeline::InputSequencer): the IMU hold makes the estimator's input independent of when the
// TOA arrives (within toa_wait_s); a failure inside the estimator is counted and survived with a restart from the
// last good state, or ends the run without losing what was computed; the parameter tables check offline settings
// as the ROS reader does.
#include <gtest/gtest.h>

#include "helpers/stations.h"

#include <algorithm>

#include "toa_imu_localization/common/synthetic.h"
#include "toa_imu_localization/eval/metrics.h"
#include "toa_imu_localization/pipeline/offline_run.h"
#include "toa_imu_localization/pipeline/stream_estimators.h"

using namespace til;
using namespace til::pipeline;

namespace {

const synthetic::SyntheticFlight& flight10() {
  static const synthetic::SyntheticFlight f = [] {
    synthetic::FlightOptions fo;
    fo.duration_s = 10.0;
    return synthetic::generateFlight(fo);
  }();
  return f;
}

struct SeqRun {
  std::vector<StreamUpdate> updates;
  std::vector<NavState> trajectory;
  size_t errors = 0;
  bool failed = false;
  std::map<std::string, size_t> rejected;
  size_t late = 0;
};

// toa_delay_s: deliver each TOA epoch this much IMU time after its stamp (as a slow generator node would).
SeqRun run(const SequencerParams& sp, double toa_delay_s, bool with_factory = true) {
  OfflineOptions opt;
  opt.stations = til::testing::paperStations(5);
  const Dataset& d = flight10().dataset;
  const auto ranges = rangesFor(d, opt, gaussianRangeSource(0.18, 1), opt.stations);
  SeqRun out;
  SequencerEvents ev;
  ev.update = [&](const StreamUpdate& u, const Epoch&) { out.updates.push_back(u); };
  auto make = [&] { return std::shared_ptr<StreamEstimator>(makeStreamEstimator("graph", opt)); };
  InputSequencer seq(sp, make(), with_factory ? InputSequencer::Factory(make) : InputSequencer::Factory(), ev);
  size_t gi = 0, ri = 0;
  auto toaUpTo = [&](double t_imu) {
    while (ri < ranges.size() && ranges[ri].t_s + toa_delay_s <= t_imu) {
      std::vector<RangeMeasurement> epoch;
      const double t = ranges[ri].t_s;
      while (ri < ranges.size() && ranges[ri].t_s == t) epoch.push_back(ranges[ri++]);
      seq.addRanges(t, epoch);
    }
  };
  for (const auto& s : d.imu) {
    while (gi < d.groundtruth.size() && d.groundtruth[gi].t_s <= s.t_s) seq.addGroundTruth(d.groundtruth[gi++]);
    toaUpTo(s.t_s);
    seq.addImu(s);
  }
  toaUpTo(1e300);  // the last epochs, published after the last IMU sample
  seq.finish();
  out.trajectory = seq.trajectory();
  out.errors = seq.errors();
  out.failed = seq.failed();
  out.rejected = seq.rejected();
  out.late = seq.lateRanges();
  return out;
}

}  // namespace

TEST(InputSequencer, TheHoldMakesTheInputIndependentOfTheTOALatency) {
  SequencerParams sp;
  const SeqRun a = run(sp, 0.0), b = run(sp, 0.25);  // 250 ms late: within toa_wait_s
  ASSERT_EQ(a.updates.size(), b.updates.size());
  ASSERT_GT(a.updates.size(), 90u);
  for (size_t i = 0; i < a.updates.size(); ++i) {
    // Bit for bit: the same epochs in the same order give the same arithmetic.
    EXPECT_EQ(a.updates[i].state.pose.p_body_in_world, b.updates[i].state.pose.p_body_in_world) << i;
    EXPECT_EQ(a.updates[i].num_ranges, b.updates[i].num_ranges) << i;
  }
  EXPECT_EQ(a.late, 0u);
  EXPECT_EQ(b.late, 0u);
  // Without the hold (toa_wait_s 0) late TOA reach the graph as late ranges: the online estimates change.
  sp.toa_wait_s = 0.0;
  const SeqRun c = run(sp, 0.04);
  EXPECT_GT(c.late, 100u);
  size_t differ = 0;
  for (size_t i = 0; i < std::min(a.updates.size(), c.updates.size()); ++i)
    differ += a.updates[i].num_ranges != c.updates[i].num_ranges;
  EXPECT_GT(differ, 10u);
}

TEST(InputSequencer, AFailureIsCountedAndSurvived) {
  SequencerParams sp;
  const SeqRun ok = run(sp, 0.0);
  sp.fail_at_epoch = 30;
  const SeqRun r = run(sp, 0.0);
  EXPECT_EQ(r.errors, 1u);
  EXPECT_FALSE(r.failed);
  // Every epoch but the failed one has a state (the restart point replaces it).
  EXPECT_EQ(r.trajectory.size(), ok.trajectory.size() - 1);
  Trajectory traj;
  for (const auto& x : r.trajectory) traj.push_back(toStamped(x.t_s, x.pose));
  const auto e = eval::positionErrors(eval::associate(traj, flight10().dataset.groundtruth));
  // The restart carries the last good state 0.1 s forward at constant velocity: the run stays of the order of the
  // undisturbed one (ATE ~0.05 m on this flight), far from a divergence.
  EXPECT_LT(e.ate_rmse_m, 0.3);
}

TEST(InputSequencer, AnEstimatorThatCannotGoOnKeepsWhatItComputed) {
  SequencerParams sp;
  sp.fail_at_epoch = 30;
  sp.max_recoveries = 0;
  const SeqRun r = run(sp, 0.0);
  EXPECT_EQ(r.errors, 1u);
  EXPECT_TRUE(r.failed);
  EXPECT_EQ(r.trajectory.size(), 30u);  // epochs 0..29
  EXPECT_EQ(r.updates.size(), 29u);
  const SeqRun n = run(sp, 0.0, /*with_factory=*/false);  // no factory: nothing to restart with
  EXPECT_TRUE(n.failed);
}

TEST(ParamTables, OfflineSettingsAreCheckedAsTheNodesCheckThem) {
  OfflineOptions opt;
  opt.stations = til::testing::paperStations(5);
  EXPECT_NO_THROW(makeStreamEstimator("eskf", opt, {{"acc_noise_scale", "20"}, {"lever_arm_body_m", "0,0,0.1"}}));
  EXPECT_THROW(makeStreamEstimator("eskf", opt, {{"acc_noise_scale", "-1"}}), std::invalid_argument);
  EXPECT_THROW(makeStreamEstimator("multilateration", opt, {{"min_stations", "1"}}), std::invalid_argument);
  EXPECT_THROW(makeStreamEstimator("graph", opt, {{"node_rate_hz", "ten"}}), std::invalid_argument);
  EXPECT_THROW(makeStreamEstimator("graph", opt, {{"node_rate_hz", "1000"}}), std::invalid_argument);  // tolerance
  EXPECT_THROW(makeStreamEstimator("pf", opt, {{"particles", "1.5"}}), std::invalid_argument);
  EXPECT_THROW(makeStreamEstimator("pf", opt, {{"no_such_key", "1"}}), std::invalid_argument);
  // The ROS keys are the table's keys.
  const auto g = settingKeys("graph");
  for (const char* k : {"node_rate_hz", "gravity_mps2", "relinearize_skip", "lever_arm_body_m", "refine_iterations"})
    EXPECT_NE(std::find(g.begin(), g.end(), k), g.end()) << k;
  const auto p = settingKeys("pf");
  for (const char* k : {"seed", "epoch_rate_hz", "acc_noise_density", "adaptive"})
    EXPECT_NE(std::find(p.begin(), p.end(), k), p.end()) << k;
  SequencerParams sp;
  sp.init.mode = "guess";
  EXPECT_EQ(sp.validate().size(), 1u);
  EXPECT_EQ(SequencerParams{}.validate(false).size(), 1u);  // ground_truth init without ground truth
}

TEST(InputSequencer, AFailingConsumerIsNotAnEstimatorFailure) {
  // An exception in the update handler (a publisher) reaches the caller (the node stops, writing its outputs); it
  // is not counted and survived as an estimator failure.
  OfflineOptions opt;
  opt.stations = til::testing::paperStations(5);
  const Dataset& d = flight10().dataset;
  const auto ranges = rangesFor(d, opt, gaussianRangeSource(0.18, 1), opt.stations);
  SequencerEvents ev;
  ev.update = [](const StreamUpdate& u, const Epoch&) {
    if (u.epoch == 5) throw std::runtime_error("publisher failed");
  };
  auto make = [&] { return std::shared_ptr<StreamEstimator>(makeStreamEstimator("graph", opt)); };
  InputSequencer seq(SequencerParams{}, make, ev);
  EXPECT_THROW(feedAsBag(d, ranges, seq), std::runtime_error);
  EXPECT_EQ(seq.errors(), 0u);
}
