/// @file heading_search.h
/// @brief The heading of a self-initialised start, found from the data: hypotheses of the initial yaw, spread
///        evenly over the circle, each an estimator of its own fed the same epochs; each is scored by the robust
///        sum of its range innovations, min(z^2, z_cap^2), and the search keeps the best. At rest the heading
///        does not show in the ranges and the scores stay together; once the vehicle accelerates horizontally, a
///        wrong heading turns the IMU's acceleration the wrong way and its innovations grow. Hypotheses that
///        converge to the same state merge; the search ends when the best one leads every other by
///        decide_margin (a likelihood ratio of exp(decide_margin / 2) for Gaussian innovations), or after
///        max_search_s with the best one then. (Multiple-hypothesis initialisation of this kind: Bar-Shalom, Li,
///        Kirubarajan, "Estimation with Applications to Tracking and Navigation", 2001, ch. 11, the multiple-model
///        approach with hypothesis pruning.)
///        The output of an epoch comes from one hypothesis, the best as of lag_epochs epochs before, stepped in
///        the calling thread: it waits for that one only. The others step on threads of their own and may fall
///        behind by up to lag_epochs; the scores, the merging, the pruning and the decision are those of each
///        epoch once every hypothesis has stepped it ("committed"), so they do not depend on the threads or on
///        their timing, and neither does anything the search gives; the warnings are passed on at the commit,
///        in the order of the hypotheses. (lag_epochs 0: every hypothesis steps each epoch before the output.)
#pragma once

#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "toa_imu_localization/estimation/stream_estimator.h"

namespace til {
namespace pipeline {

struct HeadingSearchParams {
  int hypotheses = 8;            ///< initial yaws 2 pi i / hypotheses added to the given one
  double z_cap = 5.0;            ///< a range adds min(z^2, z_cap^2) to its hypothesis' score
  double decide_margin = 50.0;   ///< the best leads every other hypothesis by this much ...
  double decide_ratio = 1.2;     ///< ... and every other scores at least this many times the best: the search ends
  double merge_yaw_rad = 0.1745; ///< two hypotheses this close in yaw ...
  double merge_pos_m = 0.3;      ///< ... and position are one (the worse-scored is dropped)
  double max_search_s = 30.0;    ///< the best hypothesis is kept after this long in any case [s]
  /// A hypothesis that trails the best by decide_margin and decide_ratio leaves the search at once (sequential
  /// pruning, the same test the decision applies to all of them together): the search costs fewer updates.
  bool prune = true;
  /// Hypotheses stepped at once (the calling thread included): 0 = one per CPU, 1 = in turn.
  int threads = 0;
  /// The output of an epoch comes from the best hypothesis as of this many epochs before, which alone the step
  /// waits for; the others may fall behind by as much (0: each step waits for every hypothesis). The decision
  /// and the pruning take effect as many epochs after the epoch they are made at.
  int lag_epochs = 25;
  std::vector<std::string> validate() const;
};

class HeadingSearch : public StreamEstimator {
 public:
  /// inner: one fresh estimator per hypothesis (p.hypotheses of them, none initialised).
  HeadingSearch(std::vector<std::shared_ptr<StreamEstimator>> inner, const HeadingSearchParams& p);
  /// Stops the hypotheses' threads, then waits for the hypotheses that left the search to be released.
  ~HeadingSearch() override;
  HeadingSearch(const HeadingSearch&) = delete;
  HeadingSearch& operator=(const HeadingSearch&) = delete;
  std::string name() const override { return out_->est->name(); }
  EpochGridParams gridParams() const override { return out_->est->gridParams(); }
  void initialize(const NavState& x0) override;
  void initializeWith(const NavState& x0, const InitialSigmas& s) override;
  bool initialized() const override { return initialized_; }
  std::optional<StreamUpdate> step(const Epoch& e) override;
  void finish() override;
  std::vector<NavState> trajectory() const override { return best().trajectory(); }
  std::optional<NavState> propagated(const std::vector<ImuPiece>& since) const override {
    return best().propagated(since);
  }
  MatX poseCovariance() const override { return best().poseCovariance(); }
  MatX poseVelocityCovariance() const override { return best().poseVelocityCovariance(); }
  Mat3 velocityCovariance() const override { return best().velocityCovariance(); }
  bool hasOrientation() const override { return best().hasOrientation(); }
  bool keepsHistory() const override { return best().keepsHistory(); }
  std::map<std::string, double> diagnostics() const override;
  StreamEstimator& active() override { return best().active(); }
  const StreamEstimator& active() const override { return best().active(); }
  /// True once one hypothesis is left.
  bool decided() const { return decided_; }
  /// Hypotheses left as of the last committed epoch.
  size_t hypothesesLeft() const { return slots_.size(); }
  /// The yaw offset [rad] of the kept (or currently best) hypothesis from the given initial yaw.
  double chosenOffsetRad() const { return out_->offset; }
  /// Seconds from the start to the epoch the decision was made at (NaN while undecided).
  double decidedAfterS() const { return decided_after_s_; }
  /// True when the decision came from the data (a clear lead, or the hypotheses merged into one), false while
  /// undecided or when max_search_s ran out with hypotheses apart (diagnostics "heading_determined").
  bool headingDetermined() const { return decided() && determined_; }

 private:
  /// What one hypothesis gave at one epoch.
  struct Result {
    std::optional<StreamUpdate> up;
    bool failed = false;
    std::string error;
    std::vector<std::string> notes;  // its warnings during that step
  };
  /// One hypothesis: its estimator, its score, and the epochs it has been given but not stepped (todo) or
  /// stepped but not committed (done). todo, done and busy are guarded by m_; a slot is stepped by one thread
  /// at a time (busy), in epoch order.
  struct Slot {
    std::shared_ptr<StreamEstimator> est;
    double offset = 0.0, score = 0.0, yaw = 0.0;
    Vec3 pos = Vec3::Zero();
    std::deque<Epoch> todo;
    std::deque<Result> done;
    bool busy = false;
    bool failed = false;             // it threw: its later epochs fail at once (the thread stepping it only)
    std::vector<std::string> notes;  // warnings of the step under way (the thread stepping it only)
  };
  using SlotPtr = std::shared_ptr<Slot>;
  StreamEstimator& best() { return *out_->est; }
  const StreamEstimator& best() const { return *out_->est; }
  void start(const NavState& x0, const InitialSigmas* s);
  /// Epochs a slot has stepped (committed ones included); m_ held.
  size_t stepped(const Slot& s) const { return committed_ + s.done.size(); }
  /// A slot that is free, has an epoch to step and has stepped fewer than limit epochs, the furthest behind; m_.
  SlotPtr pick(size_t limit) const;
  /// Steps the next epoch of a slot taken (busy) by the calling thread, with m_ held by lk (released meanwhile).
  void stepNext(Slot& s, std::unique_lock<std::mutex>& lk);
  /// Every slot's epochs up to the n-th stepped; the calling thread steps those no thread has taken.
  void helpUntil(size_t n);
  /// Brings a slot up to every epoch given, stepping it in the calling thread where no other thread has it.
  void catchUp(const SlotPtr& s);
  /// The scores, merging, pruning and decision of the oldest uncommitted epoch (which every slot has stepped);
  /// m_ held. Returns the best hypothesis' update at it; throws when every hypothesis failed at it.
  std::optional<StreamUpdate> commit();
  /// After the decision: the kept hypothesis steps what it still has, its warnings passed on; the result of the
  /// last epoch given is returned (its failure thrown if throw_failure).
  std::optional<StreamUpdate> settle(bool throw_failure);
  /// The hypotheses left, best score first (ties in the hypotheses' order): the ranking as of the last commit.
  std::vector<SlotPtr> ranking() const;
  void drop(size_t i);  // m_ held
  void workLoop();
  void stopWorkers();
  /// A hypothesis that left the search is released on a thread of its own after the step: freeing a graph of a
  /// few thousand nodes takes tens of milliseconds, which the online estimate must not wait for.
  void releaseRetired();
  void passOn(std::vector<std::string>& notes);
  HeadingSearchParams p_;
  std::vector<SlotPtr> slots_;  // left in the search, in the hypotheses' order (changed by the caller, m_ held)
  SlotPtr out_;                 // the one whose update is the output: the best, or the kept one
  std::deque<double> times_;    // t_s of the epochs given and not committed
  size_t given_ = 0, committed_ = 0;
  std::vector<std::shared_ptr<StreamEstimator>> retired_;
  std::vector<std::thread> reapers_;
  mutable std::mutex m_;
  std::condition_variable cv_;
  std::vector<std::thread> workers_;
  bool stop_ = false;
  bool initialized_ = false;
  bool decided_ = false;
  bool determined_ = false;
  double t0_ = 0.0, decided_after_s_ = std::numeric_limits<double>::quiet_NaN();
};

}  // namespace pipeline
}  // namespace til
