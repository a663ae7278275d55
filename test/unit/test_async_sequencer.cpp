// The real-time input path: pipeline::ImuOdometry (IMU-rate odometry from the newest estimate, with its propagated
// covariance; a re-anchoring integrates the buffered samples again) and pipeline::AsyncSequencer (the sequencer on
// a worker thread: the same estimator input, hence the same trajectories, as the sequencer fed directly, while
// other threads read it). Built once more under ThreadSanitizer as test_async_sequencer_tsan (CMakeLists.txt).
#include <gtest/gtest.h>

#include "helpers/stations.h"

#include <Eigen/Eigenvalues>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <random>
#include <thread>
#include <type_traits>

#ifdef __linux__
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif

#include "toa_imu_localization/common/so3.h"
#include "toa_imu_localization/sim/synthetic.h"
#include "toa_imu_localization/input/async_sequencer.h"
#include "toa_imu_localization/experiment/offline_run.h"
#include "toa_imu_localization/estimation/stream_estimators.h"

using namespace til;
using namespace til::pipeline;

namespace {

const synthetic::SyntheticFlight& perfectFlight() {
  static const synthetic::SyntheticFlight f = [] {
    auto fo = synthetic::FlightOptions::noiseFree();
    fo.duration_s = 6.0;
    return synthetic::generateFlight(fo);
  }();
  return f;
}

NavState trueState(const synthetic::SyntheticFlight& f, size_t k) {
  NavState x;
  x.t_s = f.dataset.groundtruth[k].t_s;
  x.pose = toPose3(f.dataset.groundtruth[k]);
  x.v_world = f.v_world[k];
  return x;
}

ImuOdometryParams params() {
  return ImuOdometryParams{};  // gravity kGravity, as the synthetic flight's
}

}  // namespace

TEST(ImuOdometry, FollowsAPerfectImuFromTheTrueState) {
  const auto& f = perfectFlight();
  ImuOdometry odo(params());
  const size_t k0 = 200;  // anchor at t = 1 s
  size_t out = 0;
  double worst = 0.0;
  for (size_t k = 0; k < 400; ++k) {
    if (k == k0 + 1) {
      OdometryAnchor a;
      a.state = trueState(f, k0);
      odo.reanchor(a);  // re-integrates nothing: the anchor is at the newest sample
    }
    const auto o = odo.addImu(f.dataset.imu[k]);
    if (k <= k0) {
      EXPECT_FALSE(o) << "no odometry before the first anchor";
      continue;
    }
    ASSERT_TRUE(o);
    ++out;
    EXPECT_DOUBLE_EQ(o->state.t_s, f.dataset.imu[k].t_s);
    worst = std::max(worst, (o->state.pose.p_body_in_world - f.dataset.groundtruth[k].p_body_in_world).norm());
  }
  EXPECT_EQ(out, 199u);
  // 1 s of dead reckoning with a perfect IMU: only the zero-order hold of each 5 ms sample remains (the synthetic
  // generator's own samples; test_preintegration bounds the same integration to millimetres over 1 s).
  EXPECT_LT(worst, 0.01) << "1 s of a perfect IMU from the true state";
}

// An anchor more than max_horizon_s of IMU time behind the sample (the estimator that far behind) gives no
// output, counted as stale; the time of an IMU gap does not count (it is integrated with the gap's densities).
TEST(ImuOdometry, NoOutputFromAnAnchorBeyondTheHorizon) {
  const auto& f = perfectFlight();  // 6 s at 200 Hz
  ImuOdometryParams p = params();
  p.max_horizon_s = 2.0025;  // half a sample past 2 s: no sample on the boundary
  ImuOdometry odo(p);
  OdometryAnchor a;
  a.state = trueState(f, 100);  // t = 0.5 s
  odo.reanchor(a);
  size_t out = 0;
  for (size_t k = 101; k < 1200; ++k) out += bool(odo.addImu(f.dataset.imu[k]));
  EXPECT_EQ(out, 400u) << "the samples within 2 s of the anchor";
  EXPECT_EQ(odo.stale(), 1099u - 400u);
  // A 3 s gap after the anchor (samples 101..700 missing): its 3.005 s do not count, the next 2 s do (samples
  // 701..1101: the gap's interval, then 400 sample intervals).
  ImuOdometry gap(p);
  gap.reanchor(a);
  gap.addImu(f.dataset.imu[100]);
  out = 0;
  for (size_t k = 701; k < 1200; ++k) out += bool(gap.addImu(f.dataset.imu[k]));
  EXPECT_EQ(out, 401u);
  EXPECT_EQ(gap.stale(), 499u - 401u);
}

TEST(ImuOdometry, ReanchoringEqualsAFreshPropagationFromTheNewAnchor) {
  const auto& f = perfectFlight();
  ImuOdometry a(params()), b(params());
  OdometryAnchor first;
  first.state = trueState(f, 100);
  a.reanchor(first);
  for (size_t k = 0; k <= 180; ++k) a.addImu(f.dataset.imu[k]);
  // A later anchor behind the newest sample (a smoother node at k = 150, its samples up to 180 already in): a
  // integrates 151..180 again; b starts from that anchor with the same samples.
  OdometryAnchor second;
  second.state = trueState(f, 150);
  second.state.pose.p_body_in_world += Vec3(0.3, -0.2, 0.1);  // a different estimate, visibly moved
  a.reanchor(second);
  for (size_t k = 140; k <= 150; ++k) b.addImu(f.dataset.imu[k]);
  b.reanchor(second);
  for (size_t k = 151; k <= 180; ++k) b.addImu(f.dataset.imu[k]);
  for (size_t k = 181; k < 260; ++k) {
    const auto oa = a.addImu(f.dataset.imu[k]), ob = b.addImu(f.dataset.imu[k]);
    ASSERT_TRUE(oa && ob);
    // The same pieces in the same order: identical to the last bit.
    EXPECT_EQ(oa->state.pose.p_body_in_world, ob->state.pose.p_body_in_world);
    EXPECT_EQ(oa->state.v_world, ob->state.v_world);
  }
}

// The covariance propagation is the linearisation of the propagation itself: for an anchor covariance u u^T (no
// IMU noise) the propagated covariance is (J u)(J u)^T, J the numerical Jacobian of the propagated
// [dtheta_body, dp, dv] with respect to the anchor's.
TEST(ImuOdometry, CovarianceIsTheLinearisedPropagation) {
  const auto& f = perfectFlight();
  ImuOdometryParams p = params();
  p.imu.gyro_noise_density = p.imu.acc_noise_density = p.imu.integration_sigma = 0.0;
  const size_t k0 = 300, k1 = 380;  // 0.4 s of propagation: the anchor's lag behind the newest sample at most
  auto propagate = [&](const NavState& x, const Mat9& cov, OdometryOutput* o) {
    ImuOdometry odo(p);
    for (size_t k = k0 - 5; k <= k0; ++k) odo.addImu(f.dataset.imu[k]);
    OdometryAnchor a;
    a.state = x;
    a.cov = cov;
    a.has_cov = true;
    odo.reanchor(a);
    for (size_t k = k0 + 1; k <= k1; ++k) *o = *odo.addImu(f.dataset.imu[k]);
  };
  const NavState x0 = trueState(f, k0);
  Vec9 u;
  u << 0.02, -0.01, 0.03, 0.1, 0.2, -0.1, 0.05, -0.04, 0.02;
  OdometryOutput o0, o1;
  propagate(x0, u * u.transpose(), &o1);
  propagate(x0, Mat9::Zero(), &o0);
  // Numerical J u by central differences of the perturbed anchor (h small against the perturbation's scale).
  const double h = 1e-5;
  auto perturbed = [&](double s) {
    NavState x = x0;
    x.pose.R_world_body = x0.pose.R_world_body * so3::Exp(s * u.head<3>());
    x.pose.p_body_in_world += s * u.segment<3>(3);
    x.v_world += s * u.tail<3>();
    OdometryOutput o;
    propagate(x, Mat9::Zero(), &o);
    return o;
  };
  const OdometryOutput op = perturbed(h), om = perturbed(-h);
  Vec9 Ju;
  Ju.head<3>() = so3::Log(om.state.pose.R_world_body.transpose() * op.state.pose.R_world_body) / (2 * h);
  Ju.segment<3>(3) = (op.state.pose.p_body_in_world - om.state.pose.p_body_in_world) / (2 * h);
  Ju.tail<3>() = (op.state.v_world - om.state.v_world) / (2 * h);
  Mat9 P = Mat9::Zero();
  P.topLeftCorner<6, 6>() = o1.pose_cov - o0.pose_cov;
  P.bottomRightCorner<3, 3>() = o1.vel_cov - o0.vel_cov;
  const Mat9 want = Ju * Ju.transpose();
  // Pose and velocity blocks only (the output has no pose-velocity cross term); central differences are exact to
  // O(h^2) ~ 1e-10 relative: 1e-6 of the entries' scale leaves room for the Log of a 1e-5 rotation.
  const double scale = want.cwiseAbs().maxCoeff();
  EXPECT_LT((P.topLeftCorner<6, 6>() - want.topLeftCorner<6, 6>()).cwiseAbs().maxCoeff(), 1e-6 * scale);
  EXPECT_LT((P.bottomRightCorner<3, 3>() - want.bottomRightCorner<3, 3>()).cwiseAbs().maxCoeff(), 1e-6 * scale);
  // The IMU noise adds to it: with the default densities the position variance grows beyond the anchor's.
  ImuOdometry odo(params());
  OdometryAnchor a;
  a.state = x0;
  a.cov = 1e-4 * Mat9::Identity();
  a.has_cov = true;
  odo.addImu(f.dataset.imu[k0]);
  odo.reanchor(a);
  double last = 0.0;
  for (size_t k = k0 + 1; k <= k1; ++k) {
    const auto o = odo.addImu(f.dataset.imu[k]);
    ASSERT_TRUE(o && o->has_cov);
    const double tr = o->pose_cov.bottomRightCorner<3, 3>().trace();
    EXPECT_GT(tr, last);
    last = tr;
    EXPECT_GT(Eigen::SelfAdjointEigenSolver<Mat6>(o->pose_cov).eigenvalues().minCoeff(), 0.0);
  }
}

TEST(ImuOdometry, RejectsBadSamplesAndClearsOnATimeJump) {
  const auto& f = perfectFlight();
  ImuOdometry odo(params());
  OdometryAnchor a;
  a.state = trueState(f, 10);
  odo.addImu(f.dataset.imu[10]);
  odo.reanchor(a);
  ASSERT_TRUE(odo.addImu(f.dataset.imu[11]));
  ImuSample bad = f.dataset.imu[12];
  bad.acc_mps2.x() = NAN;
  EXPECT_FALSE(odo.addImu(bad));
  EXPECT_EQ(odo.rejected().count("imu_nonfinite"), 1u);
  EXPECT_FALSE(odo.addImu(f.dataset.imu[11])) << "a repeated stamp";
  EXPECT_EQ(odo.rejected().count("imu_not_increasing"), 1u);
  const auto o = odo.addImu(f.dataset.imu[12]);
  ASSERT_TRUE(o);
  EXPECT_TRUE(o->state.pose.p_body_in_world.allFinite());
  // The bag starts again (2 s back): no odometry until the restarted estimator's anchor.
  ASSERT_TRUE(odo.addImu(f.dataset.imu[600]));
  EXPECT_FALSE(odo.addImu(f.dataset.imu[100]));
  EXPECT_FALSE(odo.anchored());
}

namespace {

struct Feed {
  Dataset flight;
  std::vector<RangeMeasurement> ranges;
  OfflineOptions opt;
};

const Feed& feed() {
  static const Feed fd = [] {
    Feed x;
    synthetic::FlightOptions fo;
    fo.duration_s = 12.0;
    x.opt.stations = til::testing::paperStations(5);
    x.flight = asPlayedFromBag(synthetic::generateFlight(fo).dataset);
    x.ranges = rangesFor(x.flight, x.opt, gaussianRangeSource(0.18, 1), x.opt.stations);
    return x;
  }();
  return fd;
}

// The bag order of feedAsBag, for any input; odometry_out collects the odometry positions, after_imu(items given
// so far) runs before each IMU sample.
template <class Seq>
void feedInBagOrder(Seq& seq, std::vector<Vec3>* odometry_out, const std::function<void(size_t)>& after_imu = {}) {
  size_t items = 0;
  const Feed& fd = feed();
  std::vector<std::pair<double, std::vector<RangeMeasurement>>> toa;
  for (const auto& r : fd.ranges) {
    if (toa.empty() || toa.back().first != r.t_s) toa.push_back({r.t_s, {}});
    toa.back().second.push_back(r);
  }
  size_t i = 0, j = 0, k = 0;
  const auto& imu = fd.flight.imu;
  const auto& gt = fd.flight.groundtruth;
  while (i < imu.size() || j < gt.size()) {
    if (j >= gt.size() || (i < imu.size() && imu[i].t_s <= gt[j].t_s)) {
      if (after_imu) after_imu(items);
      const auto o = seq.addImu(imu[i++]);
      ++items;
      if constexpr (!std::is_same_v<decltype(o), const std::optional<int>>)
        if (o && odometry_out) odometry_out->push_back(o->state.pose.p_body_in_world);
      continue;
    }
    const double t = gt[j].t_s;
    seq.addGroundTruth(gt[j++]);
    ++items;
    while (k < toa.size() && toa[k].first < t) {
      seq.addRanges(toa[k].first, toa[k].second);
      ++k, ++items;
    }
  }
}

struct DirectSeq {  // the plain InputSequencer behind the same calls
  InputSequencer& s;
  std::optional<int> addImu(const ImuSample& x) {
    s.addImu(x);
    return std::nullopt;
  }
  void addGroundTruth(const StampedPose& p) { s.addGroundTruth(p); }
  void addRanges(double t, const std::vector<RangeMeasurement>& r) { s.addRanges(t, r); }
};

InputSequencer::Factory graphFactory() {
  return [] { return std::shared_ptr<StreamEstimator>(makeStreamEstimator("graph", feed().opt)); };
}

// The reference: the plain sequencer fed in bag order.
struct DirectRun {
  InputSequencer seq{SequencerParams{}, graphFactory()};
  std::vector<NavState> trajectory;
  DirectRun() {
    DirectSeq d{seq};
    feedInBagOrder(d, nullptr);
    seq.finish();
    trajectory = seq.trajectory();
  }
};

}  // namespace

TEST(AsyncSequencer, TheWorkerGivesTheSameTrajectoriesWhileOtherThreadsRead) {
  // Reference: the sequencer fed directly.
  DirectRun reference;
  const InputSequencer& direct = reference.seq;
  const auto& ref = reference.trajectory;
  ASSERT_GT(ref.size(), 100u);

  AsyncSequencerOptions ao;
  ao.threaded = true;
  std::atomic<size_t> updates{0};
  SequencerEvents ev;
  ev.update = [&](const StreamUpdate&, const Epoch&) { ++updates; };
  AsyncSequencer async(SequencerParams{}, graphFactory(), ev, ao);
  // A reader thread, as a service or the status would read the estimator while the worker updates it.
  std::atomic<bool> done{false};
  size_t reads = 0;
  std::thread reader([&] {
    while (!done) {
      reads += async.withSequencer([](InputSequencer& s) { return s.online().size(); }) > 0;
      std::this_thread::yield();
    }
  });
  // The input paced by the worker (each sample given once the worker is done with everything before it, as at
  // real-time rates): then each sample sees the anchor of every update before it, as inline.
  std::vector<Vec3> odometry;
  feedInBagOrder(async, &odometry, [&](size_t items) {
    while (async.processed() < items) std::this_thread::yield();
  });
  // A call queued after every input runs after all of it (the order of the queue).
  const size_t online_total = direct.online().size();  // with the updates of finish()'s flush
  size_t seen = 0;
  async.post([&](InputSequencer& s) { seen = s.online().size(); }).get();
  async.finish();
  done = true;
  reader.join();
  EXPECT_LE(seen, online_total);
  EXPECT_GT(seen + 5, online_total) << "the worker had processed everything queued before the call";
  EXPECT_EQ(async.queueDropped(), 0u);
  const auto got = async.sequencer().trajectory();
  ASSERT_EQ(got.size(), ref.size());
  for (size_t i = 0; i < ref.size(); ++i) {
    EXPECT_EQ(got[i].t_s, ref[i].t_s);
    // The same input in the same order: the same numbers (nothing depends on the thread's timing).
    EXPECT_EQ(got[i].pose.p_body_in_world, ref[i].pose.p_body_in_world) << "node " << i;
  }
  EXPECT_EQ(updates.load(), async.sequencer().online().size());
  EXPECT_FALSE(async.stopped());
  // The odometry equals the inline path's (threaded = false: the offline runner's order) bit for bit, for every
  // sample from the first anchor (the initial state) on.
  AsyncSequencerOptions io;
  io.threaded = false;
  AsyncSequencer inl(SequencerParams{}, graphFactory(), {}, io);
  std::vector<Vec3> odometry_inline;
  feedInBagOrder(inl, &odometry_inline);
  inl.finish();
  ASSERT_EQ(odometry.size(), odometry_inline.size());
  EXPECT_GT(odometry.size(), feed().flight.imu.size() - 60) << "all but the samples before the first TOA epoch";
  for (size_t i = 0; i < odometry.size(); ++i) ASSERT_EQ(odometry[i], odometry_inline[i]) << "sample " << i;
}

TEST(AsyncSequencer, AWorkerWokenPerTenSamplesOrByATOAAndNicedGivesTheSameTrajectories) {
  // The ROS node's setting (worker_wake_after_imu 10, worker_nice 5): fewer wake-ups, the same input in the same
  // order, hence the same trajectory as the sequencer fed directly; a TOA epoch or a ground-truth pose wakes the
  // worker for everything queued before it.
  const auto ref = DirectRun().trajectory;

  AsyncSequencerOptions ao;
  ao.wake_after_imu = 10;
  ao.worker_nice = 5;
  SequencerEvents ev;
#ifdef __linux__
  std::atomic<int> worker_nice{-100};
  ev.update = [&](const StreamUpdate&, const Epoch&) {  // the worker thread
    worker_nice = getpriority(PRIO_PROCESS, id_t(syscall(SYS_gettid)));
  };
#endif
  AsyncSequencer async(SequencerParams{}, graphFactory(), ev, ao);
  struct Waking {  // after a TOA or a ground-truth pose, the worker gets to everything given so far
    AsyncSequencer& a;
    size_t given = 0, unwoken = 0;
    std::optional<OdometryOutput> addImu(const ImuSample& x) { return ++given, a.addImu(x); }
    void addGroundTruth(const StampedPose& p) { a.addGroundTruth(p), ++given, drained(); }
    void addRanges(double t, const std::vector<RangeMeasurement>& r) { a.addRanges(t, r), ++given, drained(); }
    void drained() {
      // Generous: the worker needs milliseconds; 30 s only fails a worker that was never woken.
      const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
      while (a.processed() < given && std::chrono::steady_clock::now() < until) std::this_thread::yield();
      unwoken += a.processed() < given;
    }
  } w{async};
  feedInBagOrder(w, nullptr);
  async.finish();
  EXPECT_EQ(w.unwoken, 0u);
  EXPECT_EQ(async.queueDropped(), 0u);
  const auto got = async.sequencer().trajectory();
  ASSERT_EQ(got.size(), ref.size());
  for (size_t i = 0; i < ref.size(); ++i) EXPECT_EQ(got[i].pose.p_body_in_world, ref[i].pose.p_body_in_world) << i;
#ifdef __linux__
  errno = 0;
  const int mine = getpriority(PRIO_PROCESS, id_t(syscall(SYS_gettid)));
  EXPECT_EQ(worker_nice.load(), std::min(19, mine + 5)) << "the worker runs 5 below the input thread";
#endif
}

TEST(AsyncSequencer, AConsumerExceptionStopsTheInputButFinishKeepsTheRun) {
  AsyncSequencerOptions ao;
  std::atomic<int> stops{0};
  ao.on_stop = [&](const std::string&) { ++stops; };
  SequencerEvents ev;
  size_t n = 0;
  ev.update = [&](const StreamUpdate&, const Epoch&) {
    if (++n == 30) throw std::runtime_error("consumer failed");
  };
  AsyncSequencer async(SequencerParams{}, graphFactory(), ev, ao);
  feedInBagOrder(async, nullptr);
  async.finish();
  EXPECT_TRUE(async.stopped());
  EXPECT_EQ(stops.load(), 1);
  EXPECT_NE(async.stopReason().find("consumer failed"), std::string::npos) << async.stopReason();
  // The run so far is kept: 30 updates (the 30th threw after its update).
  EXPECT_EQ(async.sequencer().online().size(), 30u);
  EXPECT_EQ(async.sequencer().trajectory().size(), 31u);
}

// The operation path (estimator_node's ~set_pose): a non-finite pose is refused with nothing changed; a good one
// restarts the estimator at the next TOA epoch from that pose, the odometry jumps to it, and the run so far is kept.
TEST(AsyncSequencer, SetPoseRestartsAtTheGivenPoseAndKeepsTheRun) {
  AsyncSequencerOptions io;
  io.threaded = false;
  AsyncSequencer seq(SequencerParams{}, graphFactory(), {}, io);
  const auto& gt = feed().flight.groundtruth;
  const Vec3 offset(0.5, 0.0, 0.0);
  size_t n_imu = 0;
  double t_call = 0.0;
  Vec3 given = Vec3::Zero();
  std::string refused;
  std::vector<std::pair<double, Vec3>> odo;
  struct Recording {  // the feed's calls, with the odometry kept by stamp
    AsyncSequencer& s;
    std::vector<std::pair<double, Vec3>>& odo;
    std::optional<OdometryOutput> addImu(const ImuSample& x) {
      auto o = s.addImu(x);
      if (o) odo.push_back({o->state.t_s, o->state.pose.p_body_in_world});
      return o;
    }
    void addGroundTruth(const StampedPose& p) { s.addGroundTruth(p); }
    void addRanges(double t, const std::vector<RangeMeasurement>& r) { s.addRanges(t, r); }
  } rec{seq, odo};
  feedInBagOrder(rec, nullptr, [&](size_t) {
    if (++n_imu != 1200) return;  // 6 s into the flight
    Pose3 bad;
    bad.p_body_in_world.y() = NAN;
    try {
      seq.post([&](InputSequencer& s) { s.setPose(bad, "test"); }).get();
    } catch (const std::invalid_argument& e) {
      refused = e.what();
    }
    const StampedPose& g = gt[1200];
    t_call = g.t_s;
    given = g.p_body_in_world + offset;
    seq.post([&](InputSequencer& s) {
      EXPECT_EQ(s.resets(), 0u) << "the refused call changed nothing";
      s.setPose(Pose3{toPose3(g).R_world_body, given}, "test");
    }).get();
  });
  seq.finish();
  EXPECT_NE(refused.find("not finite"), std::string::npos) << refused;
  const InputSequencer& s = seq.sequencer();
  EXPECT_EQ(s.resets(), 1u);
  EXPECT_EQ(s.errors(), 0u);
  // The odometry: none between the call and the next TOA epoch (0.2 s grid), then from the given pose (one IMU
  // sample of propagation: within 1 cm).
  const auto first_after = std::find_if(odo.begin(), odo.end(), [&](const auto& o) { return o.first > t_call; });
  ASSERT_NE(first_after, odo.end());
  EXPECT_LE(first_after->first - t_call, 0.2 + 0.006);
  EXPECT_LT((first_after->second - given).norm(), 0.01);
  // The trajectory: the run before the call and the restarted one, in time order, covering the whole flight with
  // at most the epochs between the call and the next TOA epoch missing.
  const auto traj = s.trajectory();
  for (size_t i = 1; i < traj.size(); ++i) {
    ASSERT_GT(traj[i].t_s, traj[i - 1].t_s) << "node " << i;
    EXPECT_LE(traj[i].t_s - traj[i - 1].t_s, 0.3 + 1e-9) << "node " << i;
  }
  EXPECT_GT(traj.back().t_s, gt.back().t_s - 0.5);
}

namespace {

// The bag order, except that the TOA epochs after t_split are kept back (returned): the TOA source fell behind
// the IMU, as a generator node does at a playback faster than it computes.
struct HoldingBack {
  AsyncSequencer& a;
  double t_split;
  std::vector<std::pair<double, std::vector<RangeMeasurement>>> kept;
  size_t given = 0;  // inputs handed to a
  std::optional<OdometryOutput> addImu(const ImuSample& x) { return ++given, a.addImu(x); }
  void addGroundTruth(const StampedPose& p) { a.addGroundTruth(p), ++given; }
  void addRanges(double t, const std::vector<RangeMeasurement>& r) {
    if (t > t_split) kept.push_back({t, r});
    else a.addRanges(t, r), ++given;
  }
};

size_t heldNow(AsyncSequencer& a) {
  return a.withSequencer([](InputSequencer& s) { return s.imuHeld(); });
}

}  // namespace

// A TOA stream that is still arriving (a TOA epoch received within toa_silence_s of wall time) but lags the IMU
// by seconds of IMU time: the samples wait for their epochs (up to toa_wait_live_s), so the estimator gets the
// input of the bag order and nothing arrives late. Without it (toa_silence_s 0, the IMU-time wait alone) the
// epochs after the first second all come after their nodes.
TEST(AsyncSequencer, ALiveTOAStreamBehindTheIMUIsWaitedFor) {
  const auto ref = DirectRun().trajectory;
  ASSERT_GT(ref.size(), 100u);
  const double t_split = feed().flight.imu.front().t_s + 1.0;  // the first second in order: the start

  auto behind = [&](double silence_s, size_t* late, std::vector<NavState>* traj) {
    AsyncSequencerOptions ao;
    ao.toa_silence_s = silence_s;
    AsyncSequencer async(SequencerParams{}, graphFactory(), {}, ao);
    HoldingBack h{async, t_split, {}};
    feedInBagOrder(h, nullptr);  // every IMU sample in; the TOA up to t_split
    for (const auto& e : h.kept) async.addRanges(e.first, e.second);  // then the rest, at once, in order
    async.finish();
    *late = async.sequencer().lateRanges();
    *traj = async.sequencer().trajectory();
  };
  // 5 s of wall time between two TOA epochs would be a silent stream; feeding 11 s of IMU into a queue takes
  // milliseconds, even on a loaded machine.
  size_t late = 0;
  std::vector<NavState> got;
  behind(5.0, &late, &got);
  EXPECT_EQ(late, 0u);
  ASSERT_EQ(got.size(), ref.size());
  for (size_t i = 0; i < ref.size(); ++i)
    EXPECT_EQ(got[i].pose.p_body_in_world, ref[i].pose.p_body_in_world) << "node " << i;
  behind(0.0, &late, &got);
  EXPECT_GT(late, 5u * 50u) << "10 s of 10 Hz epochs, 5 ranges each, after their nodes";
}

// A live stream that goes silent (no TOA epoch for toa_silence_s of wall time): the samples held for it go on
// after toa_wait_s of IMU time, as without the live wait, with no further input.
TEST(AsyncSequencer, ATOAStreamThatFallsSilentReleasesTheHeldSamples) {
  AsyncSequencerOptions ao;
  ao.toa_silence_s = 0.5;
  SequencerParams sp;
  AsyncSequencer async(sp, graphFactory(), {}, ao);
  const double t_split = feed().flight.imu.front().t_s + 1.0;
  HoldingBack h{async, t_split, {}};
  const auto t0 = std::chrono::steady_clock::now();
  feedInBagOrder(h, nullptr);
  // Wait for the worker to take everything in (the held samples are then in the sequencer's hold).
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (async.processed() < h.given && std::chrono::steady_clock::now() < until) std::this_thread::yield();
  const size_t held_live = heldNow(async);
  const double fed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (fed_s < 0.4)  // still live when the worker had it all (not a silence of the stream yet): 11 s held
    EXPECT_GT(held_live, 1500u) << "11 s of 200 Hz IMU held for the TOA still on its way";
  // Silent from here: within the silence and a wake-up, the hold is back to toa_wait_s of IMU time.
  size_t held = 0;
  const auto until2 = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (std::chrono::steady_clock::now() < until2) {
    held = heldNow(async);
    if (held <= size_t(sp.toa_wait_s * 200.0) + 1) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_LE(held, size_t(sp.toa_wait_s * 200.0) + 1) << "a silent stream is not waited for beyond toa_wait_s";
  EXPECT_GT(async.withSequencer([](InputSequencer& s) { return s.updates(); }), 100u)
      << "the released samples made their epochs' updates (without ranges)";
  async.finish();
}

// The pace of the IMU against the wall clock: samples stamped 100x faster than they are given make a fast
// playback within a window of half a second, those stamped as they are given (1x) a real-time one. The stamps
// follow the wall clock as measured, so a loaded machine changes the number of samples, not the pace.
TEST(AsyncSequencer, TheIMUsPaceTellsAFastPlaybackFromRealTime) {
  AsyncSequencer async(SequencerParams{}, graphFactory(), {}, AsyncSequencerOptions{});
  EXPECT_FALSE(async.imuFasterThanRealTime());
  EXPECT_FALSE(async.imuAtRealTime()) << "not measured yet";
  double stamp = 1.0;
  auto feedAt = [&](double pace, double seconds) {
    const auto t0 = std::chrono::steady_clock::now();
    auto last = t0;
    for (;;) {
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
      const auto now = std::chrono::steady_clock::now();
      stamp += pace * std::chrono::duration<double>(now - last).count();
      last = now;
      ImuSample s;
      s.t_s = stamp;
      s.acc_mps2 = Vec3(0.0, 0.0, kGravity);
      async.addImu(s);
      if (std::chrono::duration<double>(now - t0).count() > seconds) return;
    }
  };
  feedAt(100.0, 1.2);  // two windows or more
  EXPECT_TRUE(async.imuFasterThanRealTime());
  EXPECT_FALSE(async.imuAtRealTime());
  feedAt(1.0, 1.2);  // the window that spans the change, then one at 1x or more
  EXPECT_FALSE(async.imuFasterThanRealTime());
  EXPECT_TRUE(async.imuAtRealTime());
  async.finish();
}

TEST(AsyncSequencer, DownwardRangesReachTheEstimatorAsWhenFedDirectly) {
  // The heights of a downward range sensor (the ROS node's height_topic): the true height above a floor at z = 0
  // (the nearest ground-truth pose's), 1 cm noise, at the TOA epochs' stamps (node times, 5 Hz), each given before
  // the IMU sample stamped after it (the bag order). Through the worker they give the trajectory of the plain
  // sequencer fed the same calls, bit for bit.
  OfflineOptions opt = feed().opt;
  opt.estimator.max_height_range_m = 10.0;
  const auto factory = [opt] { return std::shared_ptr<StreamEstimator>(makeStreamEstimator("graph", opt)); };
  std::vector<HeightMeasurement> heights;
  {
    std::mt19937_64 rng(5);
    std::normal_distribution<double> n01;
    const auto& gt = feed().flight.groundtruth;
    size_t g = 0;
    for (const auto& r : feed().ranges) {
      if (!heights.empty() && heights.back().t_s == r.t_s) continue;
      while (g + 1 < gt.size() && std::abs(gt[g + 1].t_s - r.t_s) <= std::abs(gt[g].t_s - r.t_s)) ++g;
      HeightMeasurement h;
      h.t_s = r.t_s;
      h.range_m = gt[g].p_body_in_world.z() + 0.01 * n01(rng);
      h.sigma_m = 0.02;
      heights.push_back(h);
    }
  }
  ASSERT_GT(heights.size(), 50u);
  const auto feedWithHeights = [&](auto& seq, const std::function<void(size_t)>& paced) {
    size_t h = 0, given = 0;
    feedInBagOrder(seq, nullptr, [&](size_t items) {
      // feedInBagOrder calls this before each IMU sample; the heights up to that sample go first.
      const double t = feed().flight.imu[std::min(given, feed().flight.imu.size() - 1)].t_s;
      for (; h < heights.size() && heights[h].t_s <= t; ++h) seq.addHeight(heights[h]);
      ++given;
      if (paced) paced(items);
    });
  };
  struct DirectWithHeights : DirectSeq {
    void addHeight(const HeightMeasurement& x) { s.addHeight(x); }
  };
  InputSequencer direct(SequencerParams{}, factory);
  DirectWithHeights d{{direct}};
  feedWithHeights(d, {});
  direct.finish();
  const auto used = direct.estimator().diagnostics().at("heights_used");
  std::printf("downward ranges: %zu given, %.0f used\n", heights.size(), used);
  // Every height from the first node on (the ones before the start are dropped by the sequencer, uncounted).
  EXPECT_GT(used, 0.9 * double(heights.size()));

  AsyncSequencerOptions ao;
  ao.threaded = true;
  AsyncSequencer async(SequencerParams{}, factory, {}, ao);
  feedWithHeights(async, {});
  async.finish();
  EXPECT_EQ(async.sequencer().estimator().diagnostics().at("heights_used"), used);
  EXPECT_EQ(async.sequencer().rejected(), direct.rejected());
  const auto ref = direct.trajectory(), got = async.sequencer().trajectory();
  ASSERT_EQ(got.size(), ref.size());
  for (size_t i = 0; i < ref.size(); ++i)
    ASSERT_EQ(got[i].pose.p_body_in_world, ref[i].pose.p_body_in_world) << "node " << i;
}
