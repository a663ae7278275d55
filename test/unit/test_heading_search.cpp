// pipeline::HeadingSearch, the heading of a self-initialised start: hypotheses whose innovations grow with their
// heading error once the vehicle moves; the search keeps the one nearest the true heading, waits while the data
// cannot tell them apart (at rest), and ends after max_search_s in any case; a failing hypothesis drops out;
// hypotheses clearly worse than the best leave early (pruning) without changing the choice; the hypotheses step
// at once on threads with the same results and warnings as in turn.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <random>
#include <set>
#include <thread>

#include "toa_imu_localization/estimation/heading_search.h"

using namespace til;
using namespace til::pipeline;

namespace {

// A stand-in estimator: its heading stays where it started; each epoch gives 8 innovations, N(0, 1) at rest
// (t < t_move) and N(0, 1) + 4 |heading error| in flight (below the score cap of 5 sigma for errors under 70 deg), as a wrong heading turns the IMU's acceleration away.
class FakeEstimator : public StreamEstimator {
 public:
  FakeEstimator(double true_yaw, double t_move, std::uint64_t seed, bool fail = false)
      : true_yaw_(true_yaw), t_move_(t_move), rng_(seed), fail_(fail) {}
  /// Each step also warns (every 25th epoch), takes this long, and records the thread it ran on.
  struct Probe {
    std::mutex m;
    std::set<std::thread::id> threads;
    std::chrono::microseconds work{0};
    bool exclusive = false;  // the fakes say they must not step at the same time (as the particle filter)
  };
  Probe* probe = nullptr;
  std::atomic<int> stepped{0};  // epochs given to step()
  std::string name() const override { return "fake"; }
  EpochGridParams gridParams() const override { return {}; }
  void initialize(const NavState& x0) override { x_ = x0, init_ = true; }
  void setSearching(bool searching) override { searching_calls.push_back({searching, init_}); }
  /// setSearching() calls: (searching, whether initialize() had come before).
  std::vector<std::pair<bool, bool>> searching_calls;
  bool initialized() const override { return init_; }
  bool stepsConcurrently() const override { return !(probe && probe->exclusive); }
  std::optional<StreamUpdate> step(const Epoch& e) override {
    ++stepped;
    if (fail_ && e.t_s > 1.0) throw std::runtime_error("numerical failure");
    if (probe) {
      {
        std::lock_guard<std::mutex> lock(probe->m);
        probe->threads.insert(std::this_thread::get_id());
      }
      if (probe->work.count() > 0) std::this_thread::sleep_for(probe->work);
      if (++steps_ % 25 == 0) fault("fake_note", "step " + std::to_string(steps_) + " of seed " + std::to_string(seed_));
    }
    StreamUpdate u;
    u.t_s = e.t_s;
    u.state = x_;
    const double yaw = std::atan2(x_.pose.R_world_body(1, 0), x_.pose.R_world_body(0, 0));
    const double err = std::abs(std::remainder(yaw - true_yaw_, 2 * M_PI));
    std::normal_distribution<double> n(0.0, 1.0);
    for (int i = 0; i < 8; ++i) u.innovations.push_back({1 + i, 0, n(rng_) + (e.t_s > t_move_ ? 4.0 * err : 0.0), true});
    traj_.push_back(x_);
    return u;
  }
  std::vector<NavState> trajectory() const override { return traj_; }

 private:
  double true_yaw_, t_move_;
  std::mt19937_64 rng_;
  bool fail_, init_ = false;
  int steps_ = 0;
 public:
  std::uint64_t seed_ = 0;
 private:
  NavState x_;
  std::vector<NavState> traj_;
};

double runSearch(double true_yaw, double t_move, double t_end, HeadingSearch** out_search, std::vector<double>* t_dec,
                 int failing = -1, bool prune = true, std::vector<size_t>* left = nullptr, int threads = 0,
                 FakeEstimator::Probe* probe = nullptr, std::vector<std::string>* warnings = nullptr,
                 int lag_epochs = HeadingSearchParams().lag_epochs) {
  HeadingSearchParams p;
  p.prune = prune;
  p.threads = threads;
  p.lag_epochs = lag_epochs;
  std::vector<std::shared_ptr<StreamEstimator>> inner;
  for (int i = 0; i < p.hypotheses; ++i) {
    auto f = std::make_shared<FakeEstimator>(true_yaw, t_move, 10 + i, i == failing);
    f->probe = probe;
    f->seed_ = 10 + i;
    inner.push_back(f);
  }
  static std::unique_ptr<HeadingSearch> keep;
  keep = std::make_unique<HeadingSearch>(inner, p);
  if (warnings) keep->setWarningHandler([warnings](const std::string& m) { warnings->push_back(m); });
  NavState x0;  // yaw 0
  keep->initialize(x0);
  for (double t = 0.02; t < t_end; t += 0.02) {
    Epoch e;
    e.t_s = t;
    keep->step(e);
    if (left) left->push_back(keep->hypothesesLeft());
    if (keep->decided() && t_dec->empty()) t_dec->push_back(t);
  }
  *out_search = keep.get();
  return keep->chosenOffsetRad();
}

}  // namespace

TEST(HeadingSearch, KeepsTheHypothesisNearestTheTrueHeading) {
  for (const double true_deg : {0.0, 100.0, -150.0, 200.0}) {
    HeadingSearch* s = nullptr;
    std::vector<double> t_dec;
    const double off = runSearch(true_deg * M_PI / 180.0, 5.0, 12.0, &s, &t_dec);
    ASSERT_TRUE(s->decided()) << true_deg;
    // 8 hypotheses 45 deg apart: the kept one is within 22.5 deg of the truth.
    EXPECT_LE(std::abs(std::remainder(off - true_deg * M_PI / 180.0, 2 * M_PI)), 22.5 * M_PI / 180.0 + 1e-9) << true_deg;
    // Not before the vehicle moves (5 s): at rest the scores are alike. Then within 5 s: the scores include the
    // rest period's (about 2000 here), so the 20 % lead (decide_ratio) takes a few seconds of motion.
    ASSERT_EQ(t_dec.size(), 1u);
    EXPECT_GT(t_dec[0], 5.0);
    EXPECT_LT(t_dec[0], 10.0);
    EXPECT_EQ(s->hypothesesLeft(), 1u);
    EXPECT_TRUE(s->headingDetermined()) << true_deg;  // decided by a lead
    EXPECT_EQ(s->diagnostics().at("heading_determined"), 1.0);
  }
}

TEST(HeadingSearch, TellsItsHypothesesOfTheSearchAndTheKeptOneOfItsEnd) {
  // Each hypothesis hears, before its initialisation, that it is one (a graph lifts its maximum reach while its
  // heading may turn); the one kept hears that the search is over once it is decided, the others nothing more.
  // One estimator alone (a given heading) is not told anything: there is no search.
  HeadingSearchParams p;
  std::vector<std::shared_ptr<FakeEstimator>> fakes;
  std::vector<std::shared_ptr<StreamEstimator>> inner;
  for (int i = 0; i < p.hypotheses; ++i) {
    fakes.push_back(std::make_shared<FakeEstimator>(100.0 * M_PI / 180.0, 5.0, 10 + i));
    inner.push_back(fakes.back());
  }
  HeadingSearch search(inner, p);
  search.initialize(NavState());
  for (const auto& f : fakes) EXPECT_EQ(f->searching_calls, (std::vector<std::pair<bool, bool>>{{true, false}}));
  double t = 0.02;
  for (; t < 12.0 && !search.decided(); t += 0.02) {
    Epoch e;
    e.t_s = t;
    search.step(e);
  }
  ASSERT_TRUE(search.decided());
  EXPECT_TRUE(search.headingDetermined());  // by a lead, a few seconds after the move at 5 s
  Epoch e;
  e.t_s = t;
  search.step(e);  // the first step after the decision (the kept hypothesis has caught up)
  int told_end = 0;
  for (const auto& f : fakes) {
    ASSERT_GE(f->searching_calls.size(), 1u);
    if (f->searching_calls.size() == 2) {
      EXPECT_EQ(f->searching_calls[1], std::make_pair(false, true));
      ++told_end;
    } else {
      EXPECT_EQ(f->searching_calls.size(), 1u);
    }
  }
  EXPECT_EQ(told_end, 1);
  auto alone = std::make_shared<FakeEstimator>(0.0, 1.0, 7);
  HeadingSearchParams p1 = p;
  p1.hypotheses = 1;
  HeadingSearch one({alone}, p1);
  one.initialize(NavState());
  EXPECT_TRUE(alone->searching_calls.empty());
}

TEST(HeadingSearch, WaitsAtRestThenEndsAfterMaxSearch) {
  HeadingSearch* s = nullptr;
  std::vector<double> t_dec;
  runSearch(0.3, 1e9, 40.0, &s, &t_dec);  // never moves
  ASSERT_EQ(t_dec.size(), 1u);
  // Decided at the first epoch past the limit (epochs 0.02 s apart), and so from lag_epochs epochs after it.
  const HeadingSearchParams p;
  EXPECT_NEAR(s->decidedAfterS(), p.max_search_s, 0.021);
  EXPECT_NEAR(t_dec[0], s->decidedAfterS() + 0.02 * p.lag_epochs, 1e-6);
  // The time limit kept one hypothesis, but the data did not tell the heading: said so.
  EXPECT_TRUE(s->decided());
  EXPECT_FALSE(s->headingDetermined());
  EXPECT_EQ(s->diagnostics().at("heading_determined"), 0.0);
}

TEST(HeadingSearch, AFailingHypothesisDropsOut) {
  HeadingSearch* s = nullptr;
  std::vector<double> t_dec;
  // True heading 10 deg; the hypothesis at 0 deg (the nearest) fails: the one at 45 deg (35 deg off) is kept,
  // not the one at -45 deg (55 deg off).
  const double off = runSearch(10.0 * M_PI / 180.0, 5.0, 12.0, &s, &t_dec, /*failing=*/0);
  ASSERT_TRUE(s->decided());
  EXPECT_NEAR(std::remainder(off, 2 * M_PI), M_PI / 4, 1e-9);
  EXPECT_EQ(s->faults().count("heading_hypothesis_failed"), 1u);
}

TEST(HeadingSearch, WhenEveryHypothesisFailsTheSearchFailsAsOneEstimator) {
  // All eight fail at the same epoch: the step throws as one estimator's would, and the search still answers for
  // its name, trajectory and faults (the caller archives them before it restarts). It used to drop the last of
  // them first and then ask the empty search for its name.
  for (const int threads : {1, 0}) {
    HeadingSearchParams p;
    p.threads = threads;
    std::vector<std::shared_ptr<StreamEstimator>> inner;
    for (int i = 0; i < p.hypotheses; ++i) inner.push_back(std::make_shared<FakeEstimator>(0.0, 5.0, 10 + i, true));
    HeadingSearch s(inner, p);
    s.initialize(NavState());
    Epoch e;
    e.t_s = 0.5;
    ASSERT_TRUE(s.step(e));
    e.t_s = 1.5;  // past the fakes' failure time
    EXPECT_THROW(s.step(e), std::runtime_error);
    EXPECT_EQ(s.name(), "fake");
    EXPECT_EQ(s.hypothesesLeft(), size_t(p.hypotheses));
    EXPECT_EQ(s.trajectory().size(), 1u);  // the epoch at 0.5 s
    EXPECT_EQ(s.faults().count("heading_hypothesis_failed"), 0u);
  }
}

TEST(HeadingSearch, PruningDropsClearlyWorseHypothesesEarlyAndKeepsTheChoice) {
  for (const double true_deg : {20.0, -120.0}) {
    HeadingSearch* s = nullptr;
    std::vector<double> t_pruned, t_full;
    std::vector<size_t> left_pruned, left_full;
    const double yaw = true_deg * M_PI / 180.0;
    const double off_pruned = runSearch(yaw, 5.0, 12.0, &s, &t_pruned, -1, true, &left_pruned);
    const bool determined_pruned = s->headingDetermined();
    const double off_full = runSearch(yaw, 5.0, 12.0, &s, &t_full, -1, false, &left_full);
    EXPECT_EQ(off_pruned, off_full) << true_deg;  // the same hypothesis is kept
    EXPECT_EQ(determined_pruned, s->headingDetermined()) << true_deg;
    ASSERT_EQ(left_pruned.size(), left_full.size());
    // Without pruning all 8 step until the decision (or merge); with it, the far-off ones leave first: fewer
    // hypothesis updates in all, and never fewer than 2 before the decision (the last pair is the decision's).
    size_t work_pruned = 0, work_full = 0, min_before = 8;
    for (size_t i = 0; i < left_pruned.size(); ++i) {
      work_pruned += left_pruned[i];
      work_full += left_full[i];
      if (left_pruned[i] > 1) min_before = std::min(min_before, left_pruned[i]);
    }
    EXPECT_LT(work_pruned, work_full) << true_deg;
    EXPECT_GE(min_before, 2u);
    EXPECT_LE(t_pruned[0], t_full[0] + 1e-9) << true_deg;  // the decision's test is the same: never later
  }
}

TEST(HeadingSearch, HypothesesSteppedAtOnceGiveTheSameResultsAndWarningsAsInTurn) {
  // Threads change when a hypothesis steps, not what it computes: the kept hypothesis, the decision time, the
  // hypotheses left after every step and the warnings (in the hypotheses' order) are those of a search in turn,
  // including a hypothesis that fails (index 2) and the pruning.
  for (const double true_deg : {10.0, -120.0}) {
    HeadingSearch* s = nullptr;
    std::vector<double> t_turn, t_once;
    std::vector<size_t> left_turn, left_once;
    std::vector<std::string> w_turn, w_once;
    FakeEstimator::Probe probe_turn, probe_once;
    probe_once.work = std::chrono::microseconds(200);  // long enough for the workers to take some of each step
    const double yaw = true_deg * M_PI / 180.0;
    const double off_turn = runSearch(yaw, 5.0, 12.0, &s, &t_turn, 2, true, &left_turn, 1, &probe_turn, &w_turn);
    const auto faults_turn = s->faults().count("heading_hypothesis_failed");
    const double off_once = runSearch(yaw, 5.0, 12.0, &s, &t_once, 2, true, &left_once, 4, &probe_once, &w_once);
    EXPECT_EQ(off_turn, off_once) << true_deg;
    EXPECT_EQ(t_turn, t_once) << true_deg;
    EXPECT_EQ(left_turn, left_once) << true_deg;
    EXPECT_EQ(faults_turn, 1u);
    EXPECT_EQ(s->faults().count("heading_hypothesis_failed"), 1u);
    ASSERT_GT(w_turn.size(), 8u);  // the fakes' notes, the failure and the decision
    EXPECT_EQ(w_turn, w_once) << true_deg;
    EXPECT_EQ(probe_turn.threads.size(), 1u);  // in turn: the calling thread only
    // At once: over some 500 steps of 8 hypotheses, 200 us each, the workers took part (on any load a worker is
    // woken within the 1.4 ms the calling thread spends on the other seven at least once).
    EXPECT_GT(probe_once.threads.size(), 1u);
  }
}

TEST(HeadingSearch, HypothesesThatMustNotStepAtOnceStepInTurn) {
  // An estimator with global state (the particle filter's MRPT random generator) steps in the calling thread
  // only, whatever the threads asked for; the results are those of the search in turn.
  HeadingSearch* s = nullptr;
  std::vector<double> t_turn, t_excl;
  FakeEstimator::Probe probe_turn, probe_excl;
  probe_excl.exclusive = true;
  probe_excl.work = std::chrono::microseconds(200);  // as above: workers, if any, would take part
  const double off_turn = runSearch(0.3, 5.0, 12.0, &s, &t_turn, -1, true, nullptr, 1, &probe_turn);
  const double off_excl = runSearch(0.3, 5.0, 12.0, &s, &t_excl, -1, true, nullptr, 4, &probe_excl);
  EXPECT_EQ(off_turn, off_excl);
  EXPECT_EQ(t_turn, t_excl);
  EXPECT_EQ(probe_excl.threads.size(), 1u);
  EXPECT_EQ(*probe_excl.threads.begin(), std::this_thread::get_id());
}

TEST(HeadingSearch, TheLagChangesWhenTheDecisionTakesEffectNotWhatItIs) {
  // Lag 0 (every hypothesis steps each epoch before the output) and the default lag make the same decision at
  // the same epoch, keep the same hypothesis and give the same warnings in the same order (each epoch's at its
  // commit); the lagged search only acts on it lag_epochs epochs later. Also with a failing hypothesis.
  const int lag = HeadingSearchParams().lag_epochs;
  ASSERT_GT(lag, 0);
  for (const int failing : {-1, 0}) {
    HeadingSearch* s = nullptr;
    std::vector<double> t0, tl;
    std::vector<std::string> w0, wl;
    const double off0 = runSearch(0.5, 5.0, 12.0, &s, &t0, failing, true, nullptr, 0, nullptr, &w0, 0);
    const double dec0 = s->decidedAfterS();
    const double offl = runSearch(0.5, 5.0, 12.0, &s, &tl, failing, true, nullptr, 0, nullptr, &wl, lag);
    ASSERT_EQ(t0.size(), 1u);
    ASSERT_EQ(tl.size(), 1u);
    EXPECT_EQ(off0, offl);
    EXPECT_EQ(dec0, s->decidedAfterS());
    EXPECT_NEAR(tl[0] - t0[0], 0.02 * lag, 1e-6) << failing;
    EXPECT_EQ(w0, wl) << failing;
    EXPECT_EQ(s->faults().count("heading_hypothesis_failed"), failing >= 0 ? 1u : 0u);
  }
}

TEST(HeadingSearch, TheOutputWaitsForTheBestHypothesisOnly) {
  // In turn (one thread, so that nothing steps ahead of need): after the k-th step, the hypothesis that gave the
  // output has stepped all k epochs, and the others only the k - lag that the commits needed; the output did
  // not wait for them.
  HeadingSearchParams p;
  p.threads = 1;
  p.lag_epochs = 5;
  p.prune = false;  // every hypothesis stays (at rest their scores are alike, but a tail of the noise may prune one)
  std::vector<std::shared_ptr<FakeEstimator>> fakes;
  std::vector<std::shared_ptr<StreamEstimator>> inner;
  for (int i = 0; i < p.hypotheses; ++i) {
    fakes.push_back(std::make_shared<FakeEstimator>(0.5, 1e9, 10 + i));  // at rest: undecided for 30 s
    inner.push_back(fakes.back());
  }
  HeadingSearch s(inner, p);
  s.initialize(NavState());
  for (int k = 1; k <= 200; ++k) {
    Epoch e;
    e.t_s = 0.02 * k;
    const auto u = s.step(e);
    ASSERT_TRUE(u);
    int most = 0, least = 1 << 30, at_k = 0;
    for (const auto& f : fakes) {
      most = std::max(most, f->stepped.load());
      least = std::min(least, f->stepped.load());
      at_k += f->stepped.load() == k;
    }
    ASSERT_EQ(most, k);
    ASSERT_EQ(least, std::max(0, k - p.lag_epochs)) << k << " " << [&] { std::string o; for (const auto& f : fakes) o += std::to_string(f->stepped.load()) + " "; return o; }() << s.hypothesesLeft();
    ASSERT_GE(at_k, 1);
    EXPECT_EQ(s.trajectory().size(), size_t(k));  // the output hypothesis' own, up to this epoch
  }
  EXPECT_FALSE(s.decided());
  EXPECT_EQ(s.hypothesesLeft(), size_t(p.hypotheses));
}
