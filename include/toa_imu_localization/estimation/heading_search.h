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
///        The hypotheses share nothing, so a step runs them at once on a pool of threads (HeadingSearchParams::
///        threads); each one's result does not depend on that, and their warnings are passed on in the order of
///        the hypotheses, as a step in turn would give them.
#pragma once

#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "toa_imu_localization/common/worker_pool.h"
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
  std::vector<std::string> validate() const;
};

class HeadingSearch : public StreamEstimator {
 public:
  /// inner: one fresh estimator per hypothesis (p.hypotheses of them, none initialised).
  HeadingSearch(std::vector<std::shared_ptr<StreamEstimator>> inner, const HeadingSearchParams& p);
  /// Waits for the hypotheses that left the search to be released (see retire()).
  ~HeadingSearch() override;
  HeadingSearch(const HeadingSearch&) = delete;
  HeadingSearch& operator=(const HeadingSearch&) = delete;
  std::string name() const override { return inner_.front()->name(); }
  EpochGridParams gridParams() const override { return inner_.front()->gridParams(); }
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
  bool decided() const { return inner_.size() == 1; }
  size_t hypothesesLeft() const { return inner_.size(); }
  /// The yaw offset [rad] of the kept (or currently best) hypothesis from the given initial yaw.
  double chosenOffsetRad() const { return offset_[best_]; }
  /// Seconds from the start to the decision (NaN while undecided).
  double decidedAfterS() const { return decided_after_s_; }
  /// True when the decision came from the data (a clear lead, or the hypotheses merged into one), false while
  /// undecided or when max_search_s ran out with hypotheses apart (diagnostics "heading_determined").
  bool headingDetermined() const { return decided() && determined_; }

 private:
  StreamEstimator& best() { return *inner_[best_]; }
  const StreamEstimator& best() const { return *inner_[best_]; }
  void start(const NavState& x0, const InitialSigmas* s);
  void drop(size_t i);
  /// A hypothesis that left the search is released on a thread of its own after the step: freeing a graph of a
  /// few thousand nodes takes tens of milliseconds, which the online estimate must not wait for.
  void retire(std::shared_ptr<StreamEstimator> e) { retired_.push_back(std::move(e)); }
  void releaseRetired();
  /// The warnings each hypothesis gave during the search, passed on after its step, in the hypotheses' order.
  void passOnNotes();
  std::vector<std::shared_ptr<StreamEstimator>> retired_;
  std::vector<std::shared_ptr<std::vector<std::string>>> notes_;  // per hypothesis, as inner_
  std::unique_ptr<WorkerPool> pool_;
  std::vector<std::thread> reapers_;
  HeadingSearchParams p_;
  std::vector<std::shared_ptr<StreamEstimator>> inner_;
  std::vector<double> score_, offset_, yaw_;
  std::vector<Vec3> pos_;
  size_t best_ = 0;
  bool initialized_ = false;
  bool determined_ = false;
  double t0_ = 0.0, decided_after_s_ = std::numeric_limits<double>::quiet_NaN();
};

}  // namespace pipeline
}  // namespace til
