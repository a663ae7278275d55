#include "toa_imu_localization/input/epoch_sequencer.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "toa_imu_localization/common/input_checks.h"

namespace til {
namespace pipeline {

EpochSequencer::EpochSequencer(const EpochGridParams& g) : g_(g) {
  if (!(g_.rate_hz > 0.0) || !std::isfinite(g_.rate_hz)) throw std::invalid_argument("epoch rate must be positive");
  for (const auto& bs : g_.base_stations) stations_[bs.id] = bs.p_in_world;
}

void EpochSequencer::reject(const std::string& reason, const std::string& detail) {
  if (rejected_.add(reason) && warn_) {
    std::ostringstream os;
    os << "rejected input (" << reason << ", " << rejected_.count(reason) << " so far): " << detail;
    warn_(os.str());
  }
}

void EpochSequencer::start(double t0) {
  if (started_) throw std::logic_error("EpochSequencer::start called twice");
  started_ = true;
  t0_ = t0;
  cursor_ = t0_;
  if (last_imu_ && last_imu_->t_s > t0_) cursor_ = last_imu_->t_s;
}

void EpochSequencer::rebase(size_t epoch) {
  if (epoch == 0 || base_ + epoch >= next_) throw std::logic_error("EpochSequencer::rebase: not an epoch handed out");
  base_ += epoch;
  late_.clear();
  late_heights_.clear();
}

std::vector<Epoch> EpochSequencer::addImu(const ImuSample& s) {
  std::vector<Epoch> out;
  std::string detail;
  if (const char* why = imuRejection(s, last_imu_, &detail)) {
    reject(why, detail);
    return out;
  }
  if (!started_ || !last_imu_) {
    last_imu_ = s;
    if (started_) cursor_ = std::max(cursor_, s.t_s);
    return out;
  }
  const bool gap = s.t_s - last_imu_->t_s > g_.max_imu_gap_s;
  if (gap)
    reject("imu_gap", "IMU gap of " + std::to_string(s.t_s - last_imu_->t_s) + " s before t=" + std::to_string(s.t_s) +
                          " (bridged by the last sample, with the gap's noise densities)");
  auto piece = [&](double a, double b) {
    if (b > a) pieces_.push_back({b - a, last_imu_->gyro_radps, last_imu_->acc_mps2, gap});
  };
  for (;;) {
    const double t_next = epochTime(next_);
    if (t_next > s.t_s) break;
    piece(cursor_, t_next);
    cursor_ = t_next;
    Epoch e;
    e.index = next_ - base_;
    e.t_s = t_next;
    e.imu = std::move(pieces_);
    pieces_.clear();
    while (!pending_.empty() && pending_.front().first <= next_) {
      e.ranges.push_back(pending_.front().second);
      pending_.pop_front();
    }
    e.late = std::move(late_);
    late_.clear();
    while (!pending_heights_.empty() && pending_heights_.front().first <= next_) {
      e.heights.push_back(pending_heights_.front().second);
      pending_heights_.pop_front();
    }
    e.late_heights = std::move(late_heights_);
    late_heights_.clear();
    ++next_;
    out.push_back(std::move(e));
  }
  piece(cursor_, s.t_s);
  // A sample stamped before the start that arrives after it (the IMU behind the pose the run started from) covers
  // no time of the run: its values hold from the cursor on, which does not go back.
  cursor_ = std::max(cursor_, s.t_s);
  last_imu_ = s;
  return out;
}

bool EpochSequencer::addHeight(const HeightMeasurement& h) {
  if (!(g_.max_height_range_m > 0.0) || !started_) return false;  // not used by this estimator / before the start
  if (!isFlightTime(h.t_s) || !std::isfinite(h.range_m) || h.range_m < 0.0 || h.range_m > g_.max_height_range_m ||
      !(h.sigma_m > 0.0)) {
    reject("height_invalid", "downward range " + std::to_string(h.range_m) + " m at t=" + std::to_string(h.t_s) +
                                 " (valid: 0.." + std::to_string(g_.max_height_range_m) + " m, sigma > 0)");
    return false;
  }
  const double kf = std::round((h.t_s - t0_) * g_.rate_hz);  // h.t_s and t0_ are flight times: kf fits an integer
  if (!(kf >= 0.0) || std::abs(h.t_s - epochTime(size_t(kf))) > g_.range_time_tolerance_s) {
    reject("height_off_node_grid", "downward range at t=" + std::to_string(h.t_s) + ": no node within " +
                                       std::to_string(g_.range_time_tolerance_s) + " s");
    return false;
  }
  const size_t k = size_t(kf);
  if (k < next_) {  // its node exists: attached with the next update (a late measurement)
    if (k < base_ || k == 0) {
      reject("height_too_late", "downward range at t=" + std::to_string(h.t_s) + ": at or before the estimator's start");
      return false;
    }
    late_heights_.push_back({k - base_, h});
    return true;
  }
  auto it = pending_heights_.end();
  while (it != pending_heights_.begin() && std::make_pair((it - 1)->first, (it - 1)->second.t_s) > std::make_pair(k, h.t_s)) --it;
  pending_heights_.insert(it, {k, h});
  return true;
}

bool EpochSequencer::addRange(const RangeMeasurement& r0) {
  RangeMeasurement r = r0;
  RangeCheck check;
  check.stations = &stations_;
  check.max_range_m = g_.max_range_m;
  check.tolerance_s = g_.range_time_tolerance_s;
  check.period_s = 1.0 / g_.rate_hz;
  check.have_imu = bool(last_imu_);
  check.initialized = started_;
  check.t0_s = t0_;
  check.accepted_types = g_.accepted_types;
  std::string detail;
  double kf = 0.0;
  if (const char* why = rangeRejection(r, check, &detail, &kf)) return reject(why, detail), false;
  if (!(r.sigma_m >= g_.range_sigma_floor_m)) r.sigma_m = g_.range_sigma_floor_m;
  const size_t k = size_t(kf);
  if (k < next_) {
    if (k < base_) return reject("range_too_late", "range to BS " + std::to_string(r.bs_id) + " at t=" +
                                                       std::to_string(r.t_s) + ": before the estimator's restart"),
                          false;
    late_.push_back({k - base_, r});
    late_count_ += k > 0;  // epoch 0's ranges always come after the start (the initial state is given)
    return true;
  }
  // Keep pending ranges sorted by epoch and time (they normally arrive in order).
  auto it = pending_.end();
  while (it != pending_.begin() && std::make_pair((it - 1)->first, (it - 1)->second.t_s) > std::make_pair(k, r.t_s)) --it;
  pending_.insert(it, {k, r});
  return true;
}

}  // namespace pipeline
}  // namespace til
