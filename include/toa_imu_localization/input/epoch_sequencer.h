/// @file epoch_sequencer.h
/// @brief The estimator's epoch grid over the input streams: the input checks (common/input_checks.h), the IMU cut
///        into pieces at each epoch, ranges and heights attached to their epoch, pending and late ones (the part of
///        the InputSequencer that needs no initial state).
#pragma once

#include <deque>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "toa_imu_localization/common/reject_counter.h"
#include "toa_imu_localization/estimation/stream_estimator.h"

namespace til {
namespace pipeline {

/// Checks, epoch grid, pending and late ranges (the part of InputSequencer that needs no initial state).
class EpochSequencer {
 public:
  explicit EpochSequencer(const EpochGridParams& g);
  /// Epoch 0 at t0; IMU samples given before only set the held sample.
  void start(double t0_s);
  bool started() const { return started_; }
  /// Checks s; returns the epochs it completed (each with its IMU pieces, ranges and late ranges).
  std::vector<Epoch> addImu(const ImuSample& s);
  /// Checks r; false if rejected (counted by reason in rejected()).
  bool addRange(const RangeMeasurement& r);
  /// A downward range: attached to the epoch within range_time_tolerance_s; false if rejected (height_invalid:
  /// not finite, negative or beyond max_height_range_m; height_off_node_grid: no node within the tolerance;
  /// height_too_late: before the estimator's start or restart). One for a handed-over epoch goes to late_heights.
  bool addHeight(const HeightMeasurement& h);
  /// The estimator restarts at `epoch` (an index as handed out, > 0): epochs are numbered from it on (as epoch 0
  /// of the restarted estimator), including those of a batch already handed out that follow it (the caller
  /// renumbers them the same way: index - epoch); late ranges for earlier epochs are rejected (range_too_late).
  void rebase(size_t epoch);
  /// The IMU pieces since the last epoch (for IMU-rate odometry).
  const std::vector<ImuPiece>& openInterval() const { return pieces_; }
  double epochTime(size_t k) const { return t0_ + double(k) / g_.rate_hz; }
  const RejectCounter& rejected() const { return rejected_; }
  /// Accepted ranges that came after their epoch (> 0) had been handed over (with the IMU hold: TOA later than
  /// toa_wait_s).
  size_t lateRanges() const { return late_count_; }
  void setWarningHandler(std::function<void(const std::string&)> h) { warn_ = std::move(h); }

 private:
  void reject(const std::string& reason, const std::string& detail);
  EpochGridParams g_;
  std::map<int, Vec3> stations_;
  bool started_ = false;
  double t0_ = 0.0, cursor_ = 0.0;
  size_t next_ = 1, base_ = 0;
  std::optional<ImuSample> last_imu_;
  std::vector<ImuPiece> pieces_;
  // By the epoch (grid index) the check assigned them, in order of it and of time: handed over with that epoch
  // (comparing their stamps with the epoch's time again could give another answer at the tolerance's edge).
  std::deque<std::pair<size_t, RangeMeasurement>> pending_;
  std::deque<std::pair<size_t, HeightMeasurement>> pending_heights_;
  std::vector<std::pair<size_t, HeightMeasurement>> late_heights_;
  std::vector<std::pair<size_t, RangeMeasurement>> late_;
  RejectCounter rejected_;
  size_t late_count_ = 0;
  std::function<void(const std::string&)> warn_;
};

}  // namespace pipeline
}  // namespace til
