// The one input path (pipeline::InputSequencer): the IMU hold makes the estimator's input independent of when the
// TOA arrives (within toa_wait_s); a failure inside the estimator is counted and survived with a restart from the
// last good state, or ends the run without losing what was computed; the parameter tables check offline settings
// as the ROS reader does.
#include <gtest/gtest.h>

#include "helpers/stations.h"

#include <algorithm>
#include <functional>
#include <limits>
#include <optional>
#include <random>

#include "toa_imu_localization/sim/synthetic.h"
#include "toa_imu_localization/eval/metrics.h"
#include "toa_imu_localization/input/ground_truth_buffer.h"
#include "toa_imu_localization/experiment/offline_run.h"
#include "toa_imu_localization/estimation/stream_estimators.h"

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
  size_t lost_at_start = 0;
  std::optional<NavState> x0;  // the start (SequencerEvents::initialized)
};

// toa_delay_s: deliver each TOA epoch this much IMU time after its stamp (as a slow generator node would).
// hole: IMU samples in (hole.first, hole.first + hole.second) are left out (one sample then completes several
// epochs at once).
// before(seq, i): called before the i-th IMU sample and the inputs due with it (i = 0: before any input).
// flight: another flight than flight10's (its ground truth gives the ranges).
SeqRun run(const SequencerParams& sp, double toa_delay_s, bool with_factory = true,
           std::pair<double, double> hole = {0.0, 0.0},
           const std::function<void(InputSequencer&, size_t)>& before = {}, const Dataset* flight = nullptr) {
  OfflineOptions opt;
  opt.stations = til::testing::paperStations(5);
  const Dataset& d = flight ? *flight : flight10().dataset;
  const auto ranges = rangesFor(d, opt, gaussianRangeSource(0.18, 1), opt.stations);
  SeqRun out;
  SequencerEvents ev;
  ev.update = [&](const StreamUpdate& u, const Epoch&) { out.updates.push_back(u); };
  ev.initialized = [&](const NavState& x0) { out.x0 = x0; };
  auto make = [&] { return std::shared_ptr<StreamEstimator>(makeStreamEstimator("graph", opt)); };
  InputSequencer seq(sp, make(), with_factory ? InputSequencer::Factory(make) : InputSequencer::Factory(), ev);
  size_t gi = 0, ri = 0, i = 0;
  auto toaUpTo = [&](double t_imu) {
    while (ri < ranges.size() && ranges[ri].t_s + toa_delay_s <= t_imu) {
      std::vector<RangeMeasurement> epoch;
      const double t = ranges[ri].t_s;
      while (ri < ranges.size() && ranges[ri].t_s == t) epoch.push_back(ranges[ri++]);
      seq.addRanges(t, epoch);
    }
  };
  for (const auto& s : d.imu) {
    if (before) before(seq, i++);
    while (gi < d.groundtruth.size() && d.groundtruth[gi].t_s <= s.t_s) seq.addGroundTruth(d.groundtruth[gi++]);
    toaUpTo(s.t_s);
    if (s.t_s > hole.first && s.t_s < hole.first + hole.second) continue;
    seq.addImu(s);
  }
  toaUpTo(1e300);  // the last epochs, published after the last IMU sample
  seq.finish();
  out.trajectory = seq.trajectory();
  out.errors = seq.errors();
  out.failed = seq.failed();
  out.rejected = seq.rejected();
  out.late = seq.lateRanges();
  out.lost_at_start = seq.rangesLostAtStart();
  return out;
}

// The same updates, bit for bit: the same epochs in the same order give the same arithmetic.
void expectSameUpdates(const SeqRun& a, const SeqRun& b) {
  ASSERT_EQ(a.updates.size(), b.updates.size());
  ASSERT_GT(a.updates.size(), 90u);
  for (size_t i = 0; i < a.updates.size(); ++i) {
    EXPECT_EQ(a.updates[i].state.pose.p_body_in_world, b.updates[i].state.pose.p_body_in_world) << i;
    EXPECT_EQ(a.updates[i].num_ranges, b.updates[i].num_ranges) << i;
  }
}

}  // namespace

TEST(InputSequencer, TheHoldMakesTheInputIndependentOfTheTOALatency) {
  SequencerParams sp;
  const SeqRun a = run(sp, 0.0), b = run(sp, 0.25);  // 250 ms late: within toa_wait_s
  expectSameUpdates(a, b);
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

// A live TOA stream (setToaStreamLive: its epochs still arrive, only behind the IMU) is waited for beyond
// toa_wait_s, up to toa_wait_live_s: epochs 5 s of IMU time late give the on-time input bit for bit; past
// toa_wait_live_s, or with the stream not live, they come after their nodes.
TEST(InputSequencer, ALiveTOAStreamIsWaitedForUpToToaWaitLive) {
  SequencerParams sp;
  const auto live = [](InputSequencer& s, size_t i) {
    if (i == 0) s.setToaStreamLive(true);
  };
  const SeqRun a = run(sp, 0.0), b = run(sp, 5.0, true, {0.0, 0.0}, live);
  expectSameUpdates(a, b);
  EXPECT_EQ(b.late, 0u);
  EXPECT_GT(run(sp, 5.0).late, 100u) << "not live: waited toa_wait_s only";
  sp.toa_wait_live_s = 1.0;
  EXPECT_GT(run(sp, 5.0, true, {0.0, 0.0}, live).late, 100u) << "live, but later than toa_wait_live_s";
  // Going silent hands over at once what waited toa_wait_s: the hold is back to toa_wait_s of IMU samples.
  sp.toa_wait_live_s = 300.0;
  size_t held_live = 0, held_after = 0;
  run(sp, 5.0, true, {0.0, 0.0}, [&](InputSequencer& s, size_t i) {
    if (i == 0) s.setToaStreamLive(true);
    if (i == 1600) {  // 8 s of IMU in, the TOA up to 3 s
      held_live = s.imuHeld();
      s.setToaStreamLive(false);
      held_after = s.imuHeld();
    }
  });
  EXPECT_GT(held_live, 800u) << "some 5 s of 200 Hz IMU waiting for its TOA";
  EXPECT_LE(held_after, size_t(sp.toa_wait_s * 200.0) + 1);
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

TEST(InputSequencer, AFailureAtAnEpochOfAGapRestartsThere) {
  // A 0.35 s IMU hole: the sample after it completes three epochs at once. The first of them fails; the estimator
  // restarted there gets the other two as its epochs 1 and 2 (they used to keep the failed estimator's numbers, and
  // the restarted graph refused each of them: three failures counted for one).
  SequencerParams sp;
  const std::pair<double, double> hole(3.02, 0.35);
  const SeqRun ok = run(sp, 0.0, true, hole);
  ASSERT_EQ(ok.errors, 0u);
  size_t first = 0;  // the first epoch after the hole's start
  for (const auto& u : ok.updates)
    if (u.t_s > hole.first) {
      first = u.epoch;
      break;
    }
  ASSERT_GT(first, 10u);
  sp.fail_at_epoch = int(first);
  const SeqRun r = run(sp, 0.0, true, hole);
  EXPECT_EQ(r.errors, 1u);
  EXPECT_FALSE(r.failed);
  // Up to the failure, the undisturbed run's epochs 1 .. first - 1; from the one after it on, those of the
  // restarted estimator: 1, 2, 3, ...
  ASSERT_LT(first + 20, r.updates.size());
  for (size_t j = 0; j + 1 < first; ++j) EXPECT_EQ(r.updates[j].epoch, j + 1) << "update " << j;
  for (size_t j = first - 1; j < r.updates.size(); ++j) EXPECT_EQ(r.updates[j].epoch, j - first + 2) << "update " << j;
  EXPECT_NEAR(r.updates[first - 1].t_s, ok.updates[first].t_s, 1e-9);  // the epoch after the failed one
  EXPECT_EQ(r.trajectory.size(), ok.trajectory.size() - 1);  // every epoch but the failed one
}

TEST(InputSequencer, ATOAStampThatIsNotATimeCannotStartTheRun) {
  // Before the start, an epoch stamped NaN, and (ground_truth mode) a range stamped NaN in an epoch of its own:
  // dropped and counted. Each used to become the initial state's time (config mode: the first epoch's stamp;
  // ground_truth mode: the first buffered range's), a NaN that every epoch after it inherited. (In config mode any
  // epoch with a finite stamp starts the run, whatever its ranges.)
  for (const std::string mode : {"ground_truth", "config"}) {
    auto nan_first = [&](InputSequencer& seq, size_t i) {
      if (i > 0) return;
      RangeMeasurement r;
      r.bs_id = 1;
      r.range_m = 5.0;
      r.sigma_m = 0.2;
      r.t_s = std::numeric_limits<double>::quiet_NaN();
      seq.addRanges(r.t_s, {r});
      if (mode == "ground_truth") seq.addRanges(0.5, {r});
    };
    SequencerParams sp;
    sp.init.mode = mode;
    const SeqRun ok = run(sp, 0.0);
    const SeqRun r = run(sp, 0.0, true, {0.0, 0.0}, nan_first);
    ASSERT_FALSE(r.trajectory.empty()) << mode;
    ASSERT_EQ(r.trajectory.size(), ok.trajectory.size()) << mode;
    EXPECT_EQ(r.trajectory.front().t_s, ok.trajectory.front().t_s) << mode;
    EXPECT_EQ(r.trajectory.back().pose.p_body_in_world, ok.trajectory.back().pose.p_body_in_world) << mode;
    EXPECT_EQ(r.rejected.at("node_toa_rejected"), mode == "ground_truth" ? 2u : 1u) << mode;
  }
}

TEST(InputSequencer, AStampBeyondAnyFlightIsNoTime) {
  // An IMU sample, a TOA epoch and a ground-truth pose stamped 1e300 s, before the start and in flight: each
  // dropped and counted, and the run is the undisturbed one. A finite stamp that large used to be taken as a time:
  // a start there never advanced (t0 + k / rate is t0 for every k: epochs without end), and an IMU sample there
  // moved the sequencer's clock (a reset).
  const Dataset& d = flight10().dataset;
  OfflineOptions opt;
  opt.stations = til::testing::paperStations(5);
  const auto ranges = rangesFor(d, opt, gaussianRangeSource(0.18, 1), opt.stations);
  const SeqRun ok = run(SequencerParams(), 0.0);
  for (const size_t at : {size_t(0), size_t(400)}) {
    auto far = [&](InputSequencer& seq, size_t i) {
      if (i != at) return;
      ImuSample s = d.imu[i];
      s.t_s = 1e300;
      seq.addImu(s);
      RangeMeasurement r = ranges.front();
      r.t_s = 1e300;
      seq.addRanges(r.t_s, {r});
      StampedPose p = d.groundtruth.front();
      p.t_s = 1e300;
      seq.addGroundTruth(p);
    };
    const SeqRun r = run(SequencerParams(), 0.0, true, {0.0, 0.0}, far);
    ASSERT_EQ(r.trajectory.size(), ok.trajectory.size()) << at;
    EXPECT_EQ(r.trajectory.back().pose.p_body_in_world, ok.trajectory.back().pose.p_body_in_world) << at;
    EXPECT_EQ(r.rejected.at("imu_implausible"), 1u) << at;
    EXPECT_EQ(r.rejected.at("node_toa_rejected"), 1u) << at;
    EXPECT_EQ(r.rejected.at("node_gt_rejected"), 1u) << at;
  }
}

TEST(InputSequencer, ARunIsNotStartedFurtherFromTheIMUThanItCouldBridge) {
  // A TOA epoch and a ground-truth pose stamped 0.8 s before the flight, with max_imu_bridge_s 0.5 s: given before
  // the IMU, they start a run that the first IMU sample is then 0.8 s from (a gap over the bridge: the run restarts
  // there); given after its first sample, they cannot start a run (dropped and counted). Either used to start a
  // run 0.8 s back and bridge the difference by dead reckoning, however long (the fuzzer's 100 s: 1000 nodes).
  const Dataset& d = flight10().dataset;
  OfflineOptions opt;
  opt.stations = til::testing::paperStations(5);
  const auto ranges = rangesFor(d, opt, gaussianRangeSource(0.18, 1), opt.stations);
  // The TOA 0.25 s late (as from a slow generator): the flight's first TOA comes after its first IMU samples.
  // ground_truth mode leaves out TOA before the ground truth (the stale pose after the first one is refused as a
  // step back); config mode starts at the first TOA epoch, and is refused there.
  for (const auto& [mode, at] : std::vector<std::pair<std::string, size_t>>{{"ground_truth", 0}, {"ground_truth", 1},
                                                                            {"config", 1}}) {
    SequencerParams sp;
    sp.max_imu_bridge_s = 0.5;
    sp.init.mode = mode;
    const SeqRun ok = run(sp, 0.25);
    auto stale = [&](InputSequencer& seq, size_t i) {
      if (i != at) return;
      StampedPose p = d.groundtruth.front();
      p.t_s -= 0.8;
      seq.addGroundTruth(p);
      RangeMeasurement r = ranges.front();
      r.t_s = p.t_s;
      seq.addRanges(r.t_s, {r});
    };
    const SeqRun r = run(sp, 0.25, true, {0.0, 0.0}, stale);
    ASSERT_FALSE(r.trajectory.empty()) << mode << " " << at;
    // At most the stale start besides; at 0 the restarted run also lacks the first epoch (its TOA reached the stale
    // run, before the IMU sample that restarted it).
    EXPECT_LE(r.trajectory.size(), ok.trajectory.size() + 1) << mode << " " << at;
    EXPECT_GE(r.trajectory.size(), ok.trajectory.size() - 1) << mode << " " << at;
    EXPECT_EQ(r.trajectory.back().t_s, ok.trajectory.back().t_s) << mode << " " << at;
    // The same flight from (nearly) the same start: within the undisturbed run's own error (ATE ~0.05 m).
    EXPECT_LT((r.trajectory.back().pose.p_body_in_world - ok.trajectory.back().pose.p_body_in_world).norm(), 0.05)
        << mode << " " << at;
    if (at == 1) {
      EXPECT_EQ(r.trajectory.size(), ok.trajectory.size()) << mode;
    }
    if (mode == "config") {
      EXPECT_EQ(r.rejected.at("node_toa_rejected"), 1u);
      EXPECT_EQ(r.trajectory.back().pose.p_body_in_world, ok.trajectory.back().pose.p_body_in_world);
    }
  }
}

// At a fast playback the TOA source's first epoch comes after the IMU has run ahead by seconds of IMU time (at
// 1000x, 10 ms of wall time are 10 s of IMU). With setFastPlayback the IMU before the start is kept for
// toa_wait_live_s: a live TOA stream 25 s of IMU time behind gives the on-time run bit for bit. At real time
// (the last 10 s kept) such a start is refused until the TOA comes within reach, and the first epochs are lost.
TEST(InputSequencer, AtAFastPlaybackTheStartWaitsForATOAStreamThatLagsTheIMU) {
  static const synthetic::SyntheticFlight f = [] {
    synthetic::FlightOptions fo;
    fo.duration_s = 40.0;
    return synthetic::generateFlight(fo);
  }();
  auto runWith = [&](double toa_delay_s, bool fast) {
    return run(SequencerParams(), toa_delay_s, true, {0.0, 0.0}, [fast](InputSequencer& seq, size_t i) {
      if (i > 0) return;
      seq.setToaStreamLive(true);  // its epochs still arrive, only behind the IMU
      seq.setFastPlayback(fast);
    }, &f.dataset);
  };
  const SeqRun on_time = runWith(0.0, false), fast = runWith(25.0, true), slow = runWith(25.0, false);
  ASSERT_GT(on_time.updates.size(), 190u) << "40 s of 5 Hz TOA";
  expectSameUpdates(on_time, fast);
  EXPECT_EQ(fast.late, 0u);
  EXPECT_EQ(fast.rejected.count("node_toa_rejected"), 0u);
  EXPECT_EQ(fast.rejected.count("node_toa_start_lost"), 0u);
  // Lost input, not a bad epoch: counted apart (the node exits 1 on it).
  EXPECT_GT(slow.rejected.count("node_toa_start_lost") ? slow.rejected.at("node_toa_start_lost") : 0u, 0u);
  EXPECT_EQ(slow.rejected.count("node_toa_rejected"), 0u);
  EXPECT_GT(slow.lost_at_start, 100u) << "some 20 s of 5 ranges at 5 Hz";
  EXPECT_EQ(fast.lost_at_start, 0u);
  EXPECT_LT(slow.updates.size() + 20, on_time.updates.size()) << "the first epochs lost at real time";
}

TEST(InputSequencer, ASampleWithoutTimeDoesNotStopTheHoldBeforeTheStartFromShrinking) {
  // 60 s of 200 Hz IMU with no TOA and no ground truth (no start), a NaN-stamped sample first and a 1e300-stamped
  // one in the middle: the hold keeps the last 10 s (2001 samples), and both samples are counted as the grid
  // counts them. The NaN sample at the front used to stop the trimming (NaN < t is false): all 12001 were held.
  OfflineOptions opt;
  opt.stations = til::testing::paperStations(5);
  auto make = [&] { return std::shared_ptr<StreamEstimator>(makeStreamEstimator("graph", opt)); };
  InputSequencer seq(SequencerParams(), make(), InputSequencer::Factory(make), SequencerEvents());
  ImuSample s;
  s.acc_mps2 = Vec3(0.0, 0.0, 9.81);
  s.t_s = std::numeric_limits<double>::quiet_NaN();
  seq.addImu(s);
  for (int i = 0; i <= 12000; ++i) {
    s.t_s = 100.0 + i * 0.005;
    seq.addImu(s);
    if (i == 6000) {
      ImuSample far = s;
      far.t_s = 1e300;
      seq.addImu(far);
    }
  }
  EXPECT_FALSE(seq.initialized());
  EXPECT_LE(seq.imuHeld(), 2002u);
  EXPECT_GE(seq.imuHeld(), 2000u);
  const auto r = seq.rejected();
  EXPECT_EQ(r.count("imu_nonfinite") ? r.at("imu_nonfinite") : 0u, 1u);
  EXPECT_EQ(r.count("imu_implausible") ? r.at("imu_implausible") : 0u, 1u);
}

// init_mode auto starts from a still window of IMU and ranges. Which of the two streams arrives first (the TOA
// 30 ms behind the IMU, as through ROS, or 30 ms ahead of it) does not change the start or the run: a window is
// tried once the TOA stream has passed its end. It used to be tried at the newest IMU sample with the ranges
// received by then, so a TOA stream behind the IMU started the run at another epoch (through ROS: no stamp in
// common with the offline run of the same flight).
TEST(InputSequencer, TheSelfInitialisedStartDoesNotDependOnWhichStreamArrivesFirst) {
  // 6 s at rest 1 m above the floor, 200 Hz IMU with white noise and a gyro bias.
  Dataset d;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n01(0.0, 1.0);
  Pose3 still;
  still.p_body_in_world = Vec3(0.5, -0.3, 1.0);
  for (int i = 0; i <= 1200; ++i) {
    const double t = 1.0 + i / 200.0;
    ImuSample s;
    s.t_s = t;
    s.gyro_radps = Vec3(0.002, -0.001, 0.003) + 0.002 * Vec3(n01(rng), n01(rng), n01(rng));
    s.acc_mps2 = Vec3(0.0, 0.0, kGravity) + 0.02 * Vec3(n01(rng), n01(rng), n01(rng));
    d.imu.push_back(s);
    d.groundtruth.push_back(toStamped(t, still));
  }
  SequencerParams sp;
  sp.init.mode = "auto";
  const SeqRun a = run(sp, 0.0, true, {0.0, 0.0}, {}, &d);
  ASSERT_TRUE(a.x0.has_value());
  ASSERT_GT(a.updates.size(), 20u) << "started within the 6 s";
  EXPECT_NEAR((a.x0->pose.p_body_in_world - still.p_body_in_world).norm(), 0.0, 0.5) << "from the range fix";
  for (const double delay : {0.03, -0.03}) {
    const SeqRun b = run(sp, delay, true, {0.0, 0.0}, {}, &d);
    ASSERT_TRUE(b.x0.has_value()) << delay;
    EXPECT_EQ(b.x0->t_s, a.x0->t_s) << delay;
    EXPECT_EQ(b.x0->pose.p_body_in_world, a.x0->pose.p_body_in_world) << delay;
    ASSERT_EQ(b.updates.size(), a.updates.size()) << delay;
    for (size_t i = 0; i < a.updates.size(); ++i)
      EXPECT_EQ(b.updates[i].state.pose.p_body_in_world, a.updates[i].state.pose.p_body_in_world) << delay << " " << i;
  }
}

TEST(InputSequencer, StampsNeedNotBePositive) {
  // The same flight stamped 1000 s earlier (every stamp negative) gives the same run. Negative stamps used to read
  // as "no TOA yet": the run never started.
  OfflineOptions opt;
  opt.stations = til::testing::paperStations(5);
  const Dataset& d = flight10().dataset;
  const auto ranges = rangesFor(d, opt, gaussianRangeSource(0.18, 1), opt.stations);
  auto runShifted = [&](double shift) {
    auto make = [&] { return std::shared_ptr<StreamEstimator>(makeStreamEstimator("graph", opt)); };
    InputSequencer seq(SequencerParams(), make);
    size_t gi = 0, ri = 0;
    for (const auto& s0 : d.imu) {
      while (gi < d.groundtruth.size() && d.groundtruth[gi].t_s <= s0.t_s) {
        StampedPose p = d.groundtruth[gi++];
        p.t_s += shift;
        seq.addGroundTruth(p);
      }
      while (ri < ranges.size() && ranges[ri].t_s <= s0.t_s) {
        RangeMeasurement r = ranges[ri++];
        r.t_s += shift;
        seq.addRanges(r.t_s, {r});
      }
      ImuSample s = s0;
      s.t_s += shift;
      seq.addImu(s);
    }
    seq.finish();
    return seq.trajectory();
  };
  const auto a = runShifted(0.0), b = runShifted(-1000.0);
  ASSERT_GT(a.size(), 90u);
  ASSERT_EQ(b.size(), a.size());
  EXPECT_NEAR(b.front().t_s, a.front().t_s - 1000.0, 1e-9);
  // The stamps' rounding differs (1e-13 s at 1000 s): the arithmetic is not bit for bit the same.
  EXPECT_LT((b.back().pose.p_body_in_world - a.back().pose.p_body_in_world).norm(), 1e-6);
}

namespace {
// The graph, whose update at epoch `nan_at` (each instance once) says its state is NaN, as a diverged filter's does.
class GoesNaN : public StreamEstimator {
 public:
  GoesNaN(std::shared_ptr<StreamEstimator> inner, size_t nan_at) : inner_(std::move(inner)), nan_at_(nan_at) {}
  std::string name() const override { return inner_->name(); }
  EpochGridParams gridParams() const override { return inner_->gridParams(); }
  void initialize(const NavState& x0) override { inner_->initialize(x0); }
  bool initialized() const override { return inner_->initialized(); }
  std::optional<StreamUpdate> step(const Epoch& e) override {
    auto u = inner_->step(e);
    if (u && e.index == nan_at_) u->state.pose.p_body_in_world.x() = std::numeric_limits<double>::quiet_NaN();
    return u;
  }
  std::vector<NavState> trajectory() const override {
    auto t = inner_->trajectory();
    if (t.size() > nan_at_) t[nan_at_].pose.p_body_in_world.x() = std::numeric_limits<double>::quiet_NaN();
    return t;
  }

 private:
  std::shared_ptr<StreamEstimator> inner_;
  size_t nan_at_;
};
}  // namespace

TEST(InputSequencer, AStateThatIsNotANumberIsAFailure) {
  // The estimator's update at epoch 30 is NaN: counted as a failure and recovered from the last good state, as a
  // thrown one is (AFailureIsCountedAndSurvived); the NaN is no estimate (online or in the trajectory). It used to
  // be handed on as the update, and the run went on with it.
  OfflineOptions opt;
  opt.stations = til::testing::paperStations(5);
  const Dataset& d = flight10().dataset;
  const auto ranges = rangesFor(d, opt, gaussianRangeSource(0.18, 1), opt.stations);
  auto runWith = [&](size_t nan_at, size_t* nan_updates, size_t* errors) {
    auto make = [&] {
      return std::shared_ptr<StreamEstimator>(
          std::make_shared<GoesNaN>(std::shared_ptr<StreamEstimator>(makeStreamEstimator("graph", opt)), nan_at));
    };
    SequencerEvents ev;
    ev.update = [&](const StreamUpdate& u, const Epoch&) { *nan_updates += !u.state.pose.p_body_in_world.allFinite(); };
    InputSequencer seq(SequencerParams(), make, ev);
    size_t gi = 0, ri = 0;
    for (const auto& s : d.imu) {
      while (gi < d.groundtruth.size() && d.groundtruth[gi].t_s <= s.t_s) seq.addGroundTruth(d.groundtruth[gi++]);
      while (ri < ranges.size() && ranges[ri].t_s <= s.t_s) {
        const double t = ranges[ri].t_s;
        std::vector<RangeMeasurement> epoch;
        while (ri < ranges.size() && ranges[ri].t_s == t) epoch.push_back(ranges[ri++]);
        seq.addRanges(t, epoch);
      }
      seq.addImu(s);
    }
    seq.finish();
    EXPECT_FALSE(seq.failed());
    *errors = seq.errors();
    return seq.trajectory();
  };
  size_t nan_updates = 0, errors = 0;
  const auto clean = runWith(100000, &nan_updates, &errors);
  ASSERT_EQ(errors, 0u);
  const auto traj = runWith(30, &nan_updates, &errors);
  EXPECT_EQ(nan_updates, 0u);
  // Each graph goes NaN at its own epoch 30: the flight's epochs 30, 60 and 90 (each restart is at the failed one).
  EXPECT_EQ(errors, 3u);
  // The failed epochs' NaN left out, and the three restart points (not estimates; as in
  // AFailureIsCountedAndSurvived). The two earlier restart points used to stay in the trajectory.
  EXPECT_EQ(traj.size(), clean.size() - 3);
  for (const auto& x : traj) ASSERT_TRUE(x.pose.p_body_in_world.allFinite()) << x.t_s;
}

TEST(EpochSequencer, ASampleStampedBeforeTheStartCoversNoTimeOfTheRun) {
  // The run starts from a pose at t = 0.19 s while the IMU is still behind it: the samples stamped before the start
  // that arrive after it only set the held values. Epoch 1's pieces are (0.19, 0.29], 0.1 s; they used to reach
  // back to the first of those samples (0.3 s for a 0.1 s interval: the IMU factor's time wrong).
  EpochGridParams g;
  g.base_stations = til::testing::paperPositions(5);
  EpochSequencer seq(g);
  seq.start(0.19);
  std::vector<Epoch> epochs;
  ImuSample s;
  s.acc_mps2 = Vec3(0, 0, kGravity);
  for (double t : {-0.03, -0.025, 0.1}) {
    s.t_s = t;
    EXPECT_TRUE(seq.addImu(s).empty());
  }
  for (int i = 0; i <= 30; ++i) {
    s.t_s = 0.195 + 0.005 * i;
    for (auto& e : seq.addImu(s)) epochs.push_back(e);
  }
  ASSERT_EQ(epochs.size(), 1u);
  EXPECT_NEAR(epochs[0].t_s, 0.29, 1e-12);
  double sum = 0.0;
  for (const auto& p : epochs[0].imu) sum += p.dt_s;
  EXPECT_NEAR(sum, 0.1, 1e-12);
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
  for (const char* k : {"seed", "node_rate_hz", "acc_noise_density", "adaptive"})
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

TEST(EpochSequencer, ARangeGoesWithTheEpochItsCheckAssignedIt) {
  // With no tolerance, a range stamped t0 + 6 * 0.1 (0.6300000000000001 for t0 = 0.03) is on epoch 6 for the
  // range check (t0 + k * period), while the grid puts epoch 6 at t0 + 6 / 10 = 0.63. It used to be attached by
  // comparing its stamp with the epoch's time again: 0.6300000000000001 > 0.63, so it went with epoch 7.
  EpochGridParams g;
  g.base_stations = til::testing::paperPositions(5);
  g.range_time_tolerance_s = 0.0;
  EpochSequencer seq(g);
  seq.start(0.03);
  ImuSample s;
  s.acc_mps2 = Vec3(0, 0, kGravity);
  s.t_s = 0.03;
  EXPECT_TRUE(seq.addImu(s).empty());
  RangeMeasurement r;
  r.bs_id = g.base_stations.front().id;
  r.range_m = 5.0;
  r.sigma_m = 0.2;
  r.t_s = 0.03 + 6 * 0.1;
  ASSERT_GT(r.t_s, seq.epochTime(6));  // the case: the stamp just above the grid's time of its epoch
  ASSERT_TRUE(seq.addRange(r));
  std::vector<Epoch> epochs;
  for (int i = 1; i <= 160; ++i) {
    s.t_s = 0.03 + 0.005 * i;
    for (auto& e : seq.addImu(s)) epochs.push_back(e);
  }
  ASSERT_EQ(epochs.size(), 8u);  // 0.13 .. 0.83
  for (const auto& e : epochs) EXPECT_EQ(e.ranges.size(), e.index == 6 ? 1u : 0u) << e.index;
}

TEST(EpochSequencer, HeightsAreCheckedAndAttachedToTheirEpoch) {
  // Downward ranges: one on the grid is handed over with its epoch; the others are refused by reason. A stamp
  // beyond any flight (1e301 s: its epoch index fits no integer) used to be converted to an index all the same
  // (undefined behaviour).
  EpochGridParams g;
  g.base_stations = til::testing::paperPositions(5);
  g.max_height_range_m = 10.0;
  EpochSequencer seq(g);
  seq.start(0.0);
  auto h = [](double t, double r) { return HeightMeasurement{t, r, 0.05}; };
  EXPECT_TRUE(seq.addHeight(h(0.1, 1.2)));
  EXPECT_FALSE(seq.addHeight(h(1e301, 1.2)));
  EXPECT_FALSE(seq.addHeight(h(0.2, std::numeric_limits<double>::quiet_NaN())));
  EXPECT_FALSE(seq.addHeight(h(0.2, 12.0)));   // beyond max_height_range_m
  EXPECT_FALSE(seq.addHeight(h(0.15, 1.2)));   // between two epochs
  EXPECT_EQ(seq.rejected().count("height_invalid"), 3u);
  EXPECT_EQ(seq.rejected().count("height_off_node_grid"), 1u);
  std::vector<Epoch> epochs;
  ImuSample s;
  s.acc_mps2 = Vec3(0, 0, kGravity);
  for (int i = 0; i <= 30; ++i) {
    s.t_s = 0.005 * i;
    for (auto& e : seq.addImu(s)) epochs.push_back(e);
  }
  ASSERT_EQ(epochs.size(), 1u);  // the epoch at 0.1 s
  ASSERT_EQ(epochs[0].heights.size(), 1u);
  EXPECT_EQ(epochs[0].heights[0].range_m, 1.2);
}

TEST(EpochSequencer, PiecesHeldAcrossAGapAreMarkedAsSuch) {
  // 200 Hz samples with a 0.5 s hole after t = 1 s: the pieces that bridge the hole (and only those) are marked, so
  // that the estimators integrate them with the gap's noise densities; the gap is counted once.
  EpochGridParams g;
  g.base_stations = til::testing::paperPositions(5);
  EpochSequencer seq(g);
  seq.start(0.0);
  std::vector<Epoch> epochs;
  for (int i = 0; i <= 600; ++i) {
    const double t = i * 0.005;
    if (t > 1.0 + 1e-9 && t < 1.5 - 1e-9) continue;
    ImuSample s;
    s.t_s = t;
    s.acc_mps2 = Vec3(0, 0, kGravity);
    for (auto& e : seq.addImu(s)) epochs.push_back(e);
  }
  EXPECT_EQ(seq.rejected().count("imu_gap"), 1u);
  double gap_time = 0.0, normal_time = 0.0;
  for (const auto& e : epochs)
    for (const auto& p : e.imu) (p.gap ? gap_time : normal_time) += p.dt_s;
  EXPECT_NEAR(gap_time, 0.5, 1e-9);
  EXPECT_NEAR(gap_time + normal_time, epochs.back().t_s, 1e-9);
}

TEST(InputSequencer, AJumpForwardBeyondTheBridgeRestartsInsteadOfBridging) {
  // The IMU clock jumps 1000 s ahead (a bag skipped, a clock reset): bridging it would create 10,000 nodes of dead
  // reckoning. The run restarts there instead, initialised from the ground truth as at the start.
  OfflineOptions opt;
  opt.stations = til::testing::paperStations(5);
  const Dataset& d = flight10().dataset;
  SequencerParams sp;
  size_t resets = 0;
  SequencerEvents ev;
  ev.reset = [&](const std::string&) { ++resets; };
  auto make = [&] { return std::shared_ptr<StreamEstimator>(makeStreamEstimator("graph", opt)); };
  InputSequencer seq(sp, make, ev);
  const auto ranges = rangesFor(d, opt, gaussianRangeSource(0.18, 1), opt.stations);
  auto feed = [&](double shift, double from, double to) {
    size_t gi = 0, ri = 0;
    for (const auto& s0 : d.imu) {
      if (s0.t_s < from || s0.t_s > to) continue;
      ImuSample s = s0;
      s.t_s += shift;
      while (gi < d.groundtruth.size() && d.groundtruth[gi].t_s <= s0.t_s) {
        StampedPose p = d.groundtruth[gi++];
        p.t_s += shift;
        if (p.t_s >= from + shift) seq.addGroundTruth(p);
      }
      while (ri < ranges.size() && ranges[ri].t_s <= s0.t_s) {
        RangeMeasurement r = ranges[ri++];
        r.t_s += shift;
        if (r.t_s >= from + shift) seq.addRanges(r.t_s, {r});
      }
      seq.addImu(s);
    }
  };
  const double t0 = d.groundtruth.front().t_s;
  feed(0.0, t0, t0 + 5.0);
  feed(1000.0, t0 + 5.0, t0 + 10.0);
  seq.finish();
  EXPECT_EQ(resets, 1u);
  EXPECT_EQ(seq.resets(), 1u);
  // Two runs of about 5 s each at 10 Hz, both kept: nowhere near the 10,000 nodes a bridge would have made.
  const auto traj = seq.trajectory();
  EXPECT_LT(traj.size(), 110u);
  EXPECT_GT(traj.size(), 90u);
  EXPECT_LT(traj.front().t_s, t0 + 1.0);
  EXPECT_GT(traj.back().t_s, t0 + 1009.0);
  for (size_t i = 1; i < traj.size(); ++i) EXPECT_GT(traj[i].t_s, traj[i - 1].t_s);
  // Without a factory (one estimator, as the offline runners drive it) the run ends at the jump, keeping the first
  // part and counting an error, instead of throwing.
  InputSequencer one(sp, std::shared_ptr<StreamEstimator>(makeStreamEstimator("graph", opt)), {}, {});
  ImuSample s = d.imu.front();
  StampedPose p = d.groundtruth.front();
  one.addGroundTruth(p);
  one.addRanges(p.t_s, {});
  one.addImu(s);
  s.t_s += 0.005;
  one.addImu(s);
  s.t_s += 100.0;
  EXPECT_NO_THROW(one.addImu(s));
  EXPECT_TRUE(one.failed());
  EXPECT_EQ(one.errors(), 1u);
}

TEST(Estimator, TheInnovationGateLeavesOutGrossOutliers) {
  // 10 s synthetic flight, 5 BSs, sigma 0.18 m; every 5th range of BS 3 is 10 m long. With the 4-sigma gate (and
  // no robust kernel) those ranges are left out (counted) and the estimate is as good as without them; without the
  // gate they pull it away.
  OfflineOptions opt;
  opt.stations = til::testing::paperStations(5);
  const Dataset& d = flight10().dataset;
  const RangeSource base = gaussianRangeSource(0.18, 1);
  size_t planted = 0;
  const RangeSource bad = [&](const Trajectory& gt, const std::vector<double>& ep, const std::vector<StationConfig>& s) {
    auto rs = base(gt, ep, s);
    size_t n = 0;
    planted = 0;  // per run
    for (auto& r : rs)
      if (r.bs_id == 3 && n++ % 5 == 4) r.range_m += 10.0, ++planted;
    return rs;
  };
  auto ate = [&](const OfflineResult& r) { return eval::positionErrors(eval::associate(r.smoothed, d.groundtruth)).ate_rmse_m; };
  opt.estimator.range_robust_kernel = "none";  // the gate alone
  const OfflineResult clean = runOffline(d, opt, base);
  OfflineOptions gated = opt;
  gated.estimator.range_gate_sigmas = 4.0;
  size_t left_out = 0;
  const OfflineResult g = runOffline(d, gated, bad, {}, [&](const Estimator& e) { left_out = e.rangesGated(); });
  opt.estimator.range_gate_sigmas = 0.0;
  const OfflineResult u = runOffline(d, opt, bad);
  ASSERT_GT(planted, 5u);
  // Every planted range is gated (10 m is over 50 sigma); a clean range is gated with probability 6e-5 at 4 sigma,
  // so over ~500 ranges at most a few are.
  EXPECT_GE(left_out, planted);
  EXPECT_LE(left_out, planted + 3);
  EXPECT_LT(ate(g), 1.1 * ate(clean));
  EXPECT_GT(ate(u), 2.0 * ate(clean));
}
