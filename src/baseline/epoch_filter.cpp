#include "toa_imu_localization/baseline/epoch_filter.h"

#include "toa_imu_localization/common/input_checks.h"

#include <chrono>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace til {
namespace baseline {

std::vector<std::string> EpochInputParams::validate() const {
  std::vector<std::string> p = imu.validate();
  auto positive = [&](double v, const char* name) {
    if (!(v > 0.0) || !std::isfinite(v)) p.push_back(std::string(name) + " must be positive and finite");
  };
  positive(epoch_rate_hz, "epoch_rate_hz");
  positive(range_time_tolerance_s, "range_time_tolerance_s");
  positive(range_sigma_floor_m, "range_sigma_floor_m");
  positive(max_range_m, "max_range_m");
  positive(max_imu_gap_s, "max_imu_gap_s");
  if (base_stations.empty()) p.push_back("base_stations must not be empty");
  std::map<int, int> seen;
  for (const auto& bs : base_stations) {
    if (++seen[bs.id] > 1) p.push_back("base station id " + std::to_string(bs.id) + " appears twice");
    if (!bs.p_in_world.allFinite()) p.push_back("base station " + std::to_string(bs.id) + " position is not finite");
  }
  if (range_time_tolerance_s >= 0.5 / epoch_rate_hz) p.push_back("range_time_tolerance_s must be below half the epoch period");
  return p;
}

EpochFilterBase::EpochFilterBase(const EpochInputParams& p) : in_(p) {
  const auto problems = in_.validate();
  if (!problems.empty()) {
    std::string msg = "invalid baseline input parameters:";
    for (const auto& s : problems) msg += "\n  - " + s;
    throw std::invalid_argument(msg);
  }
  for (const auto& bs : in_.base_stations) bs_by_id_[bs.id] = bs.p_in_world;
}

void EpochFilterBase::reject(const std::string& reason, const std::string& detail) {
  if (rejected_.add(reason) && warn_) {
    std::ostringstream os;
    os << name() << ": " << reason << " (" << rejected_.count(reason) << " so far): " << detail;
    warn_(os.str());
  }
}

void EpochFilterBase::initialize(const pipeline::NavState& x0) {
  if (initialized_) throw std::logic_error(name() + ": initialize called twice");
  t0_ = x0.t_s;
  cursor_ = t0_;
  if (last_imu_ && last_imu_->t_s > t0_) cursor_ = last_imu_->t_s;
  initialized_ = true;
  start(x0);
  trajectory_.push_back(x0);
  while (!pending_.empty() && pending_.front().t_s <= t0_ + in_.range_time_tolerance_s) {
    pending_.pop_front();
    ++ranges_at_start_;
  }
}

std::vector<pipeline::StreamUpdate> EpochFilterBase::addImu(const ImuSample& s) {
  std::vector<pipeline::StreamUpdate> out;
  std::string detail;
  if (const char* why = imuRejection(s, last_imu_, &detail)) {
    reject(why, detail);
    return out;
  }
  if (!initialized_ || !last_imu_) {
    last_imu_ = s;
    if (initialized_) cursor_ = std::max(cursor_, s.t_s);
    return out;
  }
  if (s.t_s - last_imu_->t_s > in_.max_imu_gap_s)
    reject("imu_gap", "IMU gap of " + std::to_string(s.t_s - last_imu_->t_s) + " s before t=" + std::to_string(s.t_s) +
                          " (bridged by holding the last sample)");
  const double period = 1.0 / in_.epoch_rate_hz;
  auto piece = [&](double a, double b) {
    if (b > a) pieces_.push_back({b - a, last_imu_->gyro_radps, last_imu_->acc_mps2});
  };
  for (;;) {
    const double t_next = t0_ + double(next_epoch_) * period;
    if (t_next > s.t_s) break;
    piece(cursor_, t_next);
    cursor_ = t_next;
    std::vector<RangeMeasurement> rs;
    while (!pending_.empty() && pending_.front().t_s <= t_next + in_.range_time_tolerance_s) {
      rs.push_back(pending_.front());
      pending_.pop_front();
    }
    pipeline::StreamUpdate u;
    const auto t_start = std::chrono::steady_clock::now();
    const auto st = step(t_next, pieces_, rs, &u.status);
    u.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_start).count();
    pieces_.clear();
    ++next_epoch_;
    if (st) {
      u.t_s = t_next;
      u.state = *st;
      u.num_ranges = rs.size();
      trajectory_.push_back(*st);
      out.push_back(u);
    }
  }
  piece(cursor_, s.t_s);
  cursor_ = s.t_s;
  last_imu_ = s;
  return out;
}

bool EpochFilterBase::addRange(const RangeMeasurement& r0) {
  RangeMeasurement r = r0;
  const std::string where = "range to BS " + std::to_string(r.bs_id) + " at t=" + std::to_string(r.t_s);
  RangeCheck check;
  check.stations = &bs_by_id_;
  check.max_range_m = in_.max_range_m;
  check.tolerance_s = in_.range_time_tolerance_s;
  check.period_s = 1.0 / in_.epoch_rate_hz;
  check.have_imu = bool(last_imu_);
  check.initialized = initialized_;
  check.t0_s = t0_;
  std::string detail;
  double kf = 0.0;
  if (const char* why = rangeRejection(r, check, &detail, &kf)) return reject(why, detail), false;
  if (!(r.sigma_m >= in_.range_sigma_floor_m)) r.sigma_m = in_.range_sigma_floor_m;
  // Epoch 0 is the given initial state: its ranges are accepted and not used (counted in diagnostics).
  if (kf < 0.5) return ++ranges_at_start_, true;
  // A filter cannot go back: a range for an epoch already processed is dropped (the graph would still use it).
  if (size_t(kf) < next_epoch_) return reject("range_too_late", where + ": its epoch was already processed"), false;
  auto it = pending_.end();
  while (it != pending_.begin() && (it - 1)->t_s > r.t_s) --it;
  pending_.insert(it, r);
  return true;
}

}  // namespace baseline
}  // namespace til
