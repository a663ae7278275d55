#include "toa_imu_localization/input/input_sequencer.h"

#include <optional>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "toa_imu_localization/common/deployment.h"
#include "toa_imu_localization/common/input_checks.h"
#include "toa_imu_localization/estimation/range_fix.h"
#include "toa_imu_localization/estimation/static_alignment.h"

namespace til {
namespace pipeline {

// ---------------------------------------------------------------------------------------------- InputSequencer

HeadingSearchParams InitParams::headingSearch() const {
  HeadingSearchParams hp;
  hp.hypotheses = heading_hypotheses;
  hp.prune = heading_prune;
  hp.threads = heading_threads;
  hp.lag_epochs = heading_lag_epochs;
  return hp;
}

std::vector<std::string> SequencerParams::validate(bool have_ground_truth) const {
  std::vector<std::string> p;
  const auto& m = init.mode;
  if (m != "ground_truth" && m != "config" && m != "static_imu" && m != "auto")
    p.push_back("init_mode: '" + m + "' is not one of ground_truth, config, static_imu, auto");
  if (m == "ground_truth" && !have_ground_truth) p.push_back("init_mode: ground_truth needs use_ground_truth: true");
  if (!(init.static_window_s > 0)) p.push_back("static_window_s: must be > 0");
  for (const Vec3* v : {&init.position_m, &init.rpy_rad, &init.velocity_mps, &init.gyro_bias_radps, &init.acc_bias_mps2})
    if (!v->allFinite()) {
      p.push_back("initial_*: must be finite");
      break;
    }
  if (!(toa_rate_hz > 0) || !std::isfinite(toa_rate_hz)) p.push_back("toa_rate_hz: must be > 0");
  if (!(toa_wait_s >= 0) || !std::isfinite(toa_wait_s)) p.push_back("toa_wait_s: must be >= 0");
  if (!(toa_hold_extra_s >= 0) || !std::isfinite(toa_hold_extra_s)) p.push_back("toa_hold_extra_s: must be >= 0");
  if (!(toa_wait_live_s >= 0) || !std::isfinite(toa_wait_live_s)) p.push_back("toa_wait_live_s: must be >= 0");
  if (!(reset_on_time_jump_s > 0)) p.push_back("reset_on_time_jump_s: must be > 0");
  if (!(max_imu_bridge_s > 0) || !std::isfinite(max_imu_bridge_s)) p.push_back("max_imu_bridge_s: must be > 0 and finite");
  if (max_recoveries < 0) p.push_back("max_recoveries: must be >= 0");
  if (init.heading_hypotheses < 1 || init.heading_hypotheses > 36) p.push_back("heading_hypotheses: must be in 1..36");
  for (const auto& q : init.headingSearch().validate())
    if (q.rfind("heading_hypotheses", 0) != 0) p.push_back(q);
  if (!(init.auto_position_sigma_m > 0) || !std::isfinite(init.auto_position_sigma_m))
    p.push_back("auto_position_sigma_m: must be > 0 and finite");
  if (!(init.auto_tilt_sigma_rad > 0) || !std::isfinite(init.auto_tilt_sigma_rad))
    p.push_back("auto_tilt_sigma_rad: must be > 0 and finite");
  if (!(init.auto_gyro_bias_sigma_radps > 0) || !std::isfinite(init.auto_gyro_bias_sigma_radps))
    p.push_back("auto_gyro_bias_sigma_radps: must be > 0 and finite");
  if (!(reinit_window_s > 0) || !std::isfinite(reinit_window_s)) p.push_back("reinit_window_s: must be > 0 and finite");
  for (const auto& q : integrity.validate()) p.push_back(q);
  for (const auto& kv : range_bias_m)
    if (!std::isfinite(kv.second)) p.push_back("range_bias_m of BS " + std::to_string(kv.first) + ": must be finite");
  return p;
}

ParamTable SequencerParams::table() {
  ParamTable t;
  t.add("init_mode", &init.mode).add("initial_position_m", &init.position_m).add("initial_rpy_rad", &init.rpy_rad);
  t.add("initial_velocity_mps", &init.velocity_mps).add("initial_gyro_bias_radps", &init.gyro_bias_radps);
  t.add("initial_acc_bias_mps2", &init.acc_bias_mps2).add("static_window_s", &init.static_window_s);
  t.add("toa_rate_hz", &toa_rate_hz).add("toa_wait_s", &toa_wait_s).add("reset_on_time_jump_s", &reset_on_time_jump_s);
  t.add("max_recoveries", &max_recoveries).add("test_fail_at_epoch", &fail_at_epoch);
  t.add("max_imu_bridge_s", &max_imu_bridge_s).add("toa_hold_extra_s", &toa_hold_extra_s);
  t.add("toa_wait_live_s", &toa_wait_live_s);
  t.add("heading_prune", &init.heading_prune);
  t.add("heading_threads", &init.heading_threads);
  t.add("heading_lag_epochs", &init.heading_lag_epochs);
  t.add("heading_hypotheses", &init.heading_hypotheses).add("auto_position_sigma_m", &init.auto_position_sigma_m);
  t.add("auto_tilt_sigma_rad", &init.auto_tilt_sigma_rad).add("reinit_on_lost", &reinit_on_lost);
  t.add("auto_gyro_bias_sigma_radps", &init.auto_gyro_bias_sigma_radps);
  t.add("reinit_window_s", &reinit_window_s);
  t.add("integrity_window_s", &integrity.window_s).add("integrity_outlier_z", &integrity.outlier_z);
  t.add("integrity_degraded_fraction", &integrity.degraded_fraction);
  t.add("integrity_lost_fraction", &integrity.lost_fraction).add("integrity_lost_after_s", &integrity.lost_after_s);
  t.add("integrity_station_window_s", &integrity.station_window_s);
  t.add("integrity_station_fraction", &integrity.station_fraction);
  t.add("integrity_exclude_stations", &integrity.exclude_stations);
  return t;
}

InputSequencer::InputSequencer(const SequencerParams& p, Factory make, SequencerEvents events)
    : InputSequencer(p, nullptr, std::move(make), std::move(events)) {}

InputSequencer::InputSequencer(const SequencerParams& p, std::shared_ptr<StreamEstimator> first, Factory make,
                               SequencerEvents events)
    : p_(p), make_(std::move(make)), ev_(std::move(events)), monitor_((throwIfInvalid("input sequencer parameters", p.validate()), p.integrity)),
      excluded_(p.integrity) {
  if (!first && !make_) throw std::invalid_argument("InputSequencer needs an estimator or a factory");
  if (first && first->initialized()) throw std::invalid_argument("InputSequencer needs an estimator that is not initialised");
  est_ = first ? first : fresh();
  if (first && ev_.warn) est_->setWarningHandler(ev_.warn);
  grid_ = std::make_unique<EpochSequencer>(est_->gridParams());
  grid_->setWarningHandler(ev_.warn);
  for (const auto& b : est_->gridParams().base_stations) station_p_[b.id] = b.p_in_world;
}

std::shared_ptr<StreamEstimator> InputSequencer::fresh() {
  auto e = make_();
  if (!e) throw std::logic_error("InputSequencer: the factory returned no estimator");
  if (ev_.warn) e->setWarningHandler(ev_.warn);
  return e;
}

void InputSequencer::note(const std::string& reason, const std::string& what) {
  if (notes_.add(reason) && ev_.warn) ev_.warn(what + " (" + reason + ", " + std::to_string(notes_.count(reason)) + " so far)");
}

void InputSequencer::warn(const std::string& reason, const std::string& what) {
  if (own_.add(reason) && ev_.warn) ev_.warn(what + " (" + reason + ", " + std::to_string(own_.count(reason)) + " so far)");
}

void InputSequencer::reset(const std::string& why, bool keep) {
  if (!make_) {
    // Nothing to restart with (an offline run over one estimator): the run ends here, keeping what it computed.
    if (ev_.warn) ev_.warn(why + ": no estimator to restart with, the run ends here");
    if (!failed_) {
      archiveCurrent();
      failed_ = true;
    }
    ++errors_;
    last_error_ = why;
    return;
  }
  if (ev_.warn) ev_.warn(why + ": restarting the estimator");
  if (keep && est_->initialized()) archiveCurrent();  // the run so far stays
  restarted_ = false;  // the new start is an estimate of its own
  est_ = fresh();
  late_before_ += grid_->lateRanges();
  grid_ = std::make_unique<EpochSequencer>(est_->gridParams());
  grid_->setWarningHandler(ev_.warn);
  hold_.clear();
  static_window_.clear();
  toa_before_init_.clear();
  first_toa_t_ = last_toa_t_ = last_imu_t_ = pre_start_toa_t_ = trimmed_t_ = kNone;
  last_good_.reset();
  last_released_.reset();
  forced_init_.reset();
  init_sigmas_.reset();
  reinit_from_.reset();
  next_auto_try_t_ = -1e300;
  monitor_.clear();
  if (!keep) {
    archived_.clear();
    online_.clear();
    update_ms_.clear();
    step_ms_.clear();
    updates_ = 0;
  }
  ++resets_;
  if (ev_.reset) ev_.reset(why);
}

void InputSequencer::addGroundTruth(const StampedPose& p) {
  if (!gt_.empty() && p.t_s < gt_.back().t_s - p_.reset_on_time_jump_s) {
    gt_.clear();
    gt_all_.clear();
  }
  if (!gt_.add(p)) return warn("gt_rejected", "ground-truth pose not after the previous one or not finite: dropped");
  if (est_->keepsHistory()) gt_all_.push_back(gt_.back());
  if (!est_->initialized()) tryInitialize();
  else gt_.pruneBefore(gt_.back().t_s - 1.0);
}

void InputSequencer::addImu(const ImuSample& s) {
  if (failed_) return;
  // A stamp that is no time of a flight moves no clock here (the grid drops the sample: imu_nonfinite,
  // imu_implausible).
  const bool timed = isFlightTime(s.t_s);
  if (timed && s.t_s < last_imu_t_ - p_.reset_on_time_jump_s)
    reset("IMU time jumped back by " + std::to_string(last_imu_t_ - s.t_s) + " s (bag restarted?)");
  if (failed_) return;
  // A gap too long to bridge by dead reckoning (one node per period across it, all but unconstrained): the run
  // starts again there, initialised as at the start. The gap is from the newest IMU sample, or from the start
  // where that is newer (a run started from TOA and ground truth before the IMU began).
  const double since = est_->initialized() ? std::max(last_imu_t_, first_toa_t_) : last_imu_t_;
  if (timed && since > kNone && s.t_s > since + p_.max_imu_bridge_s)
    reset("IMU time jumped forward by " + std::to_string(s.t_s - since) + " s (over max_imu_bridge_s)", true);
  if (failed_) return;
  if (timed && s.t_s > last_imu_t_) last_imu_t_ = s.t_s;
  hold_.push_back(s);
  if (!est_->initialized()) {
    std::string why;
    const bool valid = !imuRejection(s, std::nullopt, &why);  // the alignment's window: valid samples only
    if (p_.init.mode == "static_imu" && valid) static_window_.push_back(s);
    // (In stamp order: the windows are found by stamp. One out of order is the grid's to count.)
    if (p_.init.mode == "auto" && valid && (static_window_.empty() || s.t_s > static_window_.back().t_s)) {
      static_window_.push_back(s);
      // Keep about the last window (trimmed in chunks: the window is a vector).
      const double w = std::max(p_.init.static_window_s, p_.reinit_window_s);
      if (static_window_.back().t_s - static_window_.front().t_s > 2.0 * w) {
        size_t n = 0;
        while (n < static_window_.size() && static_window_[n].t_s < static_window_.back().t_s - w) ++n;
        static_window_.erase(static_window_.begin(), static_window_.begin() + long(n));
      }
    }
    // The last 10 s are kept (toa_wait_live_s at a fast playback: setFastPlayback). A sample without a flight time
    // goes to the grid, which counts it as it would have at the start (imu_nonfinite, imu_implausible): it no
    // longer stops the trimming, which it used to (NaN < t is false), so that the hold grew without bound.
    const double keep_s = fast_playback_ ? std::max(10.0, p_.toa_wait_live_s) : 10.0;
    while (!hold_.empty() && (!isFlightTime(hold_.front().t_s) || hold_.front().t_s < last_imu_t_ - keep_s)) {
      if (!isFlightTime(hold_.front().t_s)) grid_->addImu(hold_.front());
      else trimmed_t_ = std::max(trimmed_t_, hold_.front().t_s);
      hold_.pop_front();
    }
    tryInitialize();
  } else {
    release(false);
  }
}

void InputSequencer::addHeight(const HeightMeasurement& h) {
  if (failed_ || !est_->initialized()) return;
  grid_->addHeight(h);
  release(false);
}

void InputSequencer::addRanges(double t, const std::vector<RangeMeasurement>& ranges_in) {
  if (failed_) return;
  // The epoch's stamp orders the TOA stream and may start the run: one that is no time of a flight (NaN, Inf,
  // beyond kMaxStampS) drops the epoch.
  if (!isFlightTime(t))
    return warn("toa_rejected", "TOA epoch stamped " + std::to_string(t) + ": its " +
                                    std::to_string(ranges_in.size()) + " ranges dropped");
  // The calibrated per-station bias (deployment range_bias_m), removed here for every estimator and caller.
  std::vector<RangeMeasurement> ranges = ranges_in;
  for (auto& r : ranges) removeRangeBias(p_.range_bias_m, &r);
  if (t < last_toa_t_ - p_.reset_on_time_jump_s)
    reset("TOA time jumped back by " + std::to_string(last_toa_t_ - t) + " s (bag restarted?)");
  if (!est_->initialized()) {
    if (first_toa_t_ == kNone) first_toa_t_ = t;
    pre_start_toa_t_ = std::max(pre_start_toa_t_, t);
    for (const auto& r : ranges) {
      // Not a time: it could not start the run (the range check drops it after the start, range_nonfinite).
      if (!isFlightTime(r.t_s)) warn("toa_rejected", "a range stamped " + std::to_string(r.t_s) + " dropped");
      else toa_before_init_.push_back(r);
    }
    // auto: the ranges of the rest window (TDOA about 400 per second); the other modes need the newest only.
    // Kept back from the older stream's newest stamp: a TOA stream ahead of the IMU keeps what its windows need.
    if (p_.init.mode == "auto") {
      const double w = std::max(p_.init.static_window_s, p_.reinit_window_s);
      const double keep_from = std::min(t, last_imu_t_) - 2.0 * w;
      while (!toa_before_init_.empty() && toa_before_init_.front().t_s < keep_from) toa_before_init_.pop_front();
    }
    while (toa_before_init_.size() > 20000) toa_before_init_.pop_front();
    tryInitialize();
    return;
  }
  for (const auto& r : ranges) {
    if (excluded_.involves(r)) {
      compareExcluded(r);
      continue;
    }
    grid_->addRange(r);
  }
  last_toa_t_ = std::max(last_toa_t_, t);
  release(false);
}

void InputSequencer::compareExcluded(const RangeMeasurement& r) {
  if (!last_good_) return;
  const NavState& x = *last_good_;
  const EpochGridParams& g = est_->gridParams();
  // The antenna at the measurement's time, carried from the newest state at its velocity.
  const Vec3 p = x.pose.p_body_in_world + x.v_world * (r.t_s - x.t_s) + x.pose.R_world_body * g.lever_arm_body_m;
  const double z = baseline::rangeResidual(r, station_p_, p) / r.sigma_m;
  for (const int id : {r.bs_id, r.ref_bs_id})
    if (id != 0 && excluded_.excluded(id)) excluded_.addResidual(id, r.t_s, z);
}

void InputSequencer::exclude(int id, double t_s, const std::string& why) {
  if (!p_.integrity.exclude_stations || excluded_.excluded(id)) return;
  excluded_.exclude(id, t_s);
  if (std::find(excluded_ever_.begin(), excluded_ever_.end(), id) == excluded_ever_.end()) excluded_ever_.push_back(id);
  // Its innovations so far judged the estimate with it; from here the others judge the estimate without it (the
  // RAIM/FDE sense: once the faulty measurement is excluded, the solution of the rest is usable). A station left
  // out at the start stays flagged for its window (tryInitialize).
  monitor_.forget(id);
  note("station_excluded", "station " + std::to_string(id) + " left out of the estimator at t=" + std::to_string(t_s) +
                               " (" + why + "); its measurements are compared with the estimate until they agree again");
}

void InputSequencer::excludeStations(double t_s) {
  if (!p_.integrity.exclude_stations) return;
  for (const int id : excluded_.readmit(t_s))
    note("station_readmitted", "station " + std::to_string(id) + " taken back at t=" + std::to_string(t_s) +
                                   ": its measurements agree with the estimate again");
  // One station at a time (the single-fault assumption of RAIM/FDE), and only while the others agree with the
  // estimate: their outlier fraction under half the degraded fraction. An estimate gone off makes its stations
  // look faulty one after the other; leaving them out would only fit the estimate (and hide that it is off).
  // Several suspected at once point at the estimate too: none is left out. Enough stations must remain to fix a
  // position (4) besides the one left out.
  // (Its own innovations, not a flag: a station just taken back is still flagged for the rest of its window.)
  if (!excluded_.empty()) return;
  const std::vector<int>& suspects = monitor_.inconsistent();
  if (suspects.size() == 1 && est_->gridParams().base_stations.size() >= 1 + 4 &&
      monitor_.statisticWithout(suspects[0]) < 0.5 * p_.integrity.degraded_fraction)
    exclude(suspects[0], t_s, "most of its measurements are outliers");
}

// The initial state from the data received so far, or nothing yet:
//  - ground_truth: the ground-truth pose interpolated at the first TOA epoch the ground truth covers (earlier
//    epochs are dropped), velocity from the buffer's quadratic fit (GroundTruthBuffer::initialStateAt);
//  - config: the initial_* values at the first TOA stamp;
//  - static_imu: levelling + gyro bias over static_window_s of IMU, started at the first TOA epoch after the window.
std::optional<NavState> InputSequencer::initialState() {
  const InitParams& c = p_.init;
  NavState x0;
  x0.bias << c.gyro_bias_radps, c.acc_bias_mps2;
  if (forced_init_) {  // setPose: the given state at the first TOA epoch since
    if (toa_before_init_.empty()) return std::nullopt;
    x0 = *forced_init_;
    x0.t_s = toa_before_init_.front().t_s;
    return x0;
  }
  if (c.mode == "ground_truth") {
    if (gt_.empty()) return std::nullopt;
    while (!toa_before_init_.empty() && toa_before_init_.front().t_s < gt_.front().t_s - 1e-9) toa_before_init_.pop_front();
    if (toa_before_init_.empty()) {
      first_toa_t_ = kNone;
      return std::nullopt;
    }
    first_toa_t_ = toa_before_init_.front().t_s;
    const auto x = gt_.initialStateAt(first_toa_t_);
    if (!x) return std::nullopt;
    x0.t_s = x->t_s;
    x0.pose = x->pose;
    x0.v_world = x->v_world;
  } else if (c.mode == "config") {
    x0.t_s = first_toa_t_;
    const Vec3& rpy = c.rpy_rad;
    x0.pose.R_world_body = (Eigen::AngleAxisd(rpy.z(), Vec3::UnitZ()) * Eigen::AngleAxisd(rpy.y(), Vec3::UnitY()) *
                            Eigen::AngleAxisd(rpy.x(), Vec3::UnitX())).toRotationMatrix();
    x0.pose.p_body_in_world = c.position_m;
    x0.v_world = c.velocity_mps;
  } else if (c.mode == "auto") {
    return autoInitialState();
  } else {  // static_imu
    if (static_window_.empty() || static_window_.back().t_s - static_window_.front().t_s < c.static_window_s)
      return std::nullopt;
    const auto al = alignStatic(static_window_, c.rpy_rad.z());
    if (!al.ok) {
      warn("static_alignment", "static alignment failed, retrying with the next window: " + al.problem);
      static_window_.clear();
      return std::nullopt;
    }
    const double t_end = static_window_.back().t_s;
    while (!toa_before_init_.empty() && toa_before_init_.front().t_s < t_end) toa_before_init_.pop_front();
    if (toa_before_init_.empty()) return std::nullopt;  // wait for the next TOA epoch
    x0.t_s = toa_before_init_.front().t_s;
    x0.pose.R_world_body = al.R_world_body;
    x0.pose.p_body_in_world = c.position_m;
    x0.v_world = c.velocity_mps;
    x0.bias.head<3>() = al.gyro_bias_radps;
  }
  return x0;
}

std::optional<NavState> InputSequencer::autoInitialState() {
  const InitParams& c = p_.init;
  const double w = reinit_from_ ? p_.reinit_window_s : c.static_window_s;
  if (static_window_.empty() || toa_before_init_.empty()) return std::nullopt;
  // The windows tried end at IMU samples 0.1 s apart (the first at or after next_auto_try_t_), and one is tried
  // only once the TOA stream has passed its end. So the ranges and IMU samples a window holds are those stamped
  // within it, whichever stream arrived first: the start is the same offline, through ROS at any pace, and with
  // the callbacks at any priority.
  while (true) {
    double from = std::max(next_auto_try_t_, static_window_.front().t_s + w);
    if (reinit_from_) from = std::max(from, reinit_since_t_ + w);
    const auto end = std::lower_bound(static_window_.begin(), static_window_.end(), from,
                                      [](const ImuSample& s, double t) { return s.t_s < t; });
    if (end == static_window_.end() || !(pre_start_toa_t_ >= end->t_s)) return std::nullopt;
    const double t_end = end->t_s;
    next_auto_try_t_ = t_end + 0.1;  // a failed window is tried again 0.1 s later
    if (auto x0 = autoInitialStateAt(t_end, w)) return x0;
  }
}

std::optional<NavState> InputSequencer::autoInitialStateAt(double t_end, double w) {
  const InitParams& c = p_.init;
  const double t_begin = t_end - w;
  std::vector<RangeMeasurement> rs;
  for (const auto& r : toa_before_init_)
    if (r.t_s >= t_begin && r.t_s <= t_end) rs.push_back(r);
  if (rs.empty()) return std::nullopt;
  NavState x0;
  InitialSigmas sig;
  const double n = double(std::max(1, c.heading_hypotheses));
  // The heading's prior: half the spacing of the hypotheses (one of them is that close to the truth), or
  // unknown (pi) with a single hypothesis.
  const double yaw_sigma = c.heading_hypotheses > 1 ? M_PI / n : M_PI;
  if (reinit_from_) {
    // In flight after a loss: the last attitude and biases (roll and pitch stay observable from the IMU), the
    // heading searched again around the last one, the velocity unknown.
    x0 = *reinit_from_;
    x0.v_world.setZero();
    sig.rot_rad = Vec3(c.auto_tilt_sigma_rad, c.auto_tilt_sigma_rad, yaw_sigma);
    sig.vel_mps = 2.0;
  } else {
    std::vector<ImuSample> win;
    for (const auto& s : static_window_)
      if (s.t_s >= t_begin && s.t_s <= t_end) win.push_back(s);
    const auto al = alignStatic(win, c.rpy_rad.z(), 20, std::numeric_limits<double>::infinity(),
                                std::numeric_limits<double>::infinity());
    const Vec3& fm = al.mean_specific_force_mps2;
    if (!al.ok || std::abs(fm.norm() - kGravity) > 0.4 || al.gyro_bias_radps.norm() > 0.1) {
      note("auto_init_moving", "init_mode auto: waiting for the vehicle to be still (window ending at t=" +
                                   std::to_string(t_end) + ": mean specific force " + std::to_string(fm.norm()) +
                                   " m/s^2, mean rate " + std::to_string(al.gyro_bias_radps.norm()) + " rad/s" +
                                   (al.ok ? std::string() : ", " + al.problem) + ")");
      return std::nullopt;
    }
    x0.pose.R_world_body = al.R_world_body;
    x0.bias.head<3>() = al.gyro_bias_radps;
    x0.bias.tail<3>() = c.acc_bias_mps2;
    x0.v_world.setZero();
    sig.rot_rad = Vec3(c.auto_tilt_sigma_rad, c.auto_tilt_sigma_rad, yaw_sigma);
    sig.vel_mps = 0.1;  // still (a vibrating vehicle on the floor or a hover)
    sig.gyro_bias_radps = c.auto_gyro_bias_sigma_radps;  // measured over the still window
  }
  const EpochGridParams g = est_->gridParams();
  const std::map<int, Vec3>& bs = station_p_;
  auto fix = baseline::fixPosition(rs, bs);
  // One station that the others contradict (e.g. moved since the survey): left out of the fix, named, and the
  // integrity degraded from the start (below).
  int faulty = 0;
  {
    baseline::RangeFix without;
    faulty = baseline::findFaultyStation(rs, bs, fix, &without);
    if (faulty) fix = without;
  }
  if (!fix.ok) {
    note("auto_init_no_fix", "init_mode auto: no position from the " + std::to_string(rs.size()) +
                                 " ranges of the window ending at t=" + std::to_string(t_end) + ": " + fix.problem);
    return std::nullopt;
  }
  const double fix_sigma = std::sqrt(std::max(0.0, fix.covariance.diagonal().maxCoeff()));
  // A station whose measurements the fix of all the others does not explain (most beyond 3 sigma; e.g. one
  // moved since the survey): named, and the integrity degraded for the monitor's station window from the start.
  std::vector<int> odd;
  if (faulty) odd.push_back(faulty);
  for (const auto& kv : fix.per_station)
    if (kv.second.first >= p_.integrity.station_min &&
        double(kv.second.second) >= p_.integrity.station_fraction * double(kv.second.first))
      odd.push_back(kv.first);
  if (!odd.empty() && fix.per_station.size() >= odd.size() + 2) {
    std::string ids;
    for (const int id : odd) ids += (ids.empty() ? "" : ", ") + std::to_string(id);
    const std::string why = "station" + std::string(odd.size() > 1 ? "s " : " ") + ids +
                            " inconsistent with the others at the start (the range fix leaves most of its ranges "
                            "beyond 3 sigma)";
    note("integrity_station_at_start", "integrity degraded: " + why);
    init_flagged_ = odd;
    init_flagged_why_ = why;
  }
  // In flight the window's fix is smeared by the motion over it (about 1 m/s x w / 2).
  const double extra = c.auto_position_sigma_m + (reinit_from_ ? 0.5 * w : 0.0);
  sig.pos_m = Vec3::Constant(std::hypot(fix_sigma, extra));
  x0.t_s = rs.front().t_s;  // the newest range of the window (the start's epoch)
  for (const auto& r : rs) x0.t_s = std::max(x0.t_s, r.t_s);
  x0.pose.p_body_in_world = fix.p - x0.pose.R_world_body * g.lever_arm_body_m;
  init_sigmas_ = sig;
  if (ev_.warn)
    ev_.warn(std::string("init_mode auto: ") + (reinit_from_ ? "re-initialised" : "initialised") + " at t=" +
             std::to_string(x0.t_s) + " from " + std::to_string(fix.inliers) + " of " + std::to_string(fix.used) +
             " ranges (position std " + std::to_string(fix_sigma) + " m), heading searched over " +
             std::to_string(c.heading_hypotheses) + " hypotheses");
  return x0;
}

void InputSequencer::tryInitialize() {
  if (first_toa_t_ == kNone || est_->initialized()) return;
  init_sigmas_.reset();
  const auto x0 = initialState();
  if (!x0) return;
  // The IMU since this start is no longer all kept (TOA behind the IMU), or what is kept begins more than
  // max_imu_bridge_s after it (the run would bridge the difference by dead reckoning, as a gap). The TOA that old
  // cannot start it; the next try takes those left.
  double kept = last_imu_t_;
  for (const auto& s : hold_)  // the oldest with a flight time (one without waits for the grid to count it)
    if (isFlightTime(s.t_s)) {
      kept = std::min(kept, s.t_s);
      break;
    }
  const double oldest =
      std::max(kept - p_.max_imu_bridge_s, std::nextafter(trimmed_t_, std::numeric_limits<double>::infinity()));
  if (x0->t_s < oldest) {
    const size_t n = toa_before_init_.size();
    toa_before_init_.erase(std::remove_if(toa_before_init_.begin(), toa_before_init_.end(),
                                          [&](const RangeMeasurement& r) { return !(r.t_s >= oldest); }),
                           toa_before_init_.end());
    const size_t dropped = n - toa_before_init_.size();
    // Where the IMU since the start was dropped from the hold, the TOA came too late for the IMU it goes with: lost
    // input (the node exits 1), not a bad epoch (one stamped before the IMU begins).
    const bool lost = x0->t_s <= trimmed_t_;
    if (lost) ranges_lost_at_start_ += dropped;
    warn(lost ? "toa_start_lost" : "toa_rejected",
         "a start at t=" + std::to_string(x0->t_s) + ", " + std::to_string(last_imu_t_ - x0->t_s) +
             " s before the newest IMU sample, refused (" +
             (lost ? std::string("the IMU since it is no longer kept")
                   : std::string("over max_imu_bridge_s before the IMU kept")) +
             "): " + std::to_string(dropped) + " ranges dropped");
    first_toa_t_ = kNone;
    for (const auto& r : toa_before_init_) first_toa_t_ = first_toa_t_ == kNone ? r.t_s : std::min(first_toa_t_, r.t_s);
    return;
  }
  if (init_sigmas_) {
    // Self-initialised: the heading is searched over hypotheses, each an estimator of its own.
    const int n = p_.init.heading_hypotheses;
    if (n > 1 && make_) {
      std::vector<std::shared_ptr<StreamEstimator>> inner{est_};
      for (int i = 1; i < n; ++i) inner.push_back(fresh());
      est_ = std::make_shared<HeadingSearch>(inner, p_.init.headingSearch());
      if (ev_.warn) est_->setWarningHandler(ev_.warn);
    }
    est_->initializeWith(*x0, *init_sigmas_);
    // The stations this start found inconsistent are those left out (a re-initialisation judges them again).
    excluded_.clear();
    if (!init_flagged_.empty()) {
      for (const int id : init_flagged_) exclude(id, x0->t_s, "inconsistent with the others at the start");
      monitor_.flagStations(init_flagged_, x0->t_s + p_.integrity.station_window_s, init_flagged_why_);
      rememberSuspects(init_flagged_);
      init_flagged_.clear();
    }
    if (reinit_from_) ++reinits_;
    reinit_from_.reset();
  } else {
    est_->initialize(*x0);
  }
  forced_init_.reset();
  grid_->start(x0->t_s);
  first_toa_t_ = x0->t_s;
  last_good_ = *x0;
  if (ev_.initialized) ev_.initialized(*x0);
  // The first IMU sample used is the first at or after t0; the ranges from t0 on (epoch 0's become late ranges of
  // epoch 1: the graph attaches them to node 0).
  while (!hold_.empty() && hold_.front().t_s < x0->t_s) hold_.pop_front();
  const double tol = est_->gridParams().range_time_tolerance_s;
  for (const auto& r : toa_before_init_) {
    if (r.t_s < x0->t_s - tol) continue;  // epochs before the start are not part of this run
    if (excluded_.involves(r)) continue;
    grid_->addRange(r);
    last_toa_t_ = std::max(last_toa_t_, r.t_s);
  }
  toa_before_init_.clear();
  static_window_.clear();
  release(false);
}

void InputSequencer::setFastPlayback(bool fast) { fast_playback_ = fast; }

void InputSequencer::setToaStreamLive(bool live) {
  const bool was = toa_live_;
  toa_live_ = live;
  if (was && !live && !failed_) release(false);
}

void InputSequencer::release(bool flush) {
  if (!est_->initialized()) return;
  const double period = 1.0 / p_.toa_rate_hz;
  while (!hold_.empty() && !failed_) {
    const ImuSample s = hold_.front();
    // Every TOA epoch <= s.t_s (+ toa_hold_extra_s) has arrived.
    const bool toa_in = s.t_s + p_.toa_hold_extra_s < last_toa_t_ + period - 1e-4;
    // Its epoch is late: waited long enough (longer while the TOA stream is live, i.e. the epoch is on its way).
    const double wait = toa_live_ ? std::max(p_.toa_wait_s, p_.toa_wait_live_s) : p_.toa_wait_s;
    const bool waited = last_imu_t_ - s.t_s >= wait;
    if (!(flush || toa_in || waited || !isFlightTime(s.t_s))) break;  // no time: let the grid drop it now
    hold_.pop_front();
    // The epochs s completed (several where it bridges a gap) are handed over one at a time. One that fails
    // restarts the estimator at it: those after it are numbered from it, as the grid now numbers them. One that
    // loses the integrity resets the run: those after it belong to no estimator and go with the hold.
    std::vector<Epoch> epochs = grid_->addImu(s);
    const size_t resets = resets_;
    size_t restart = 0;  // the epoch (numbered as the batch is) the estimator last restarted at
    for (auto& e : epochs) {
      if (failed_ || resets_ != resets) break;
      e.index -= restart;
      const size_t errors = errors_;
      deliver(e);
      if (errors_ != errors && !failed_) restart += e.index;  // recover() rebased the grid at e
    }
    if (ev_.imu && isFlightTime(s.t_s) && s.gyro_radps.allFinite() && s.acc_mps2.allFinite()) {
      last_released_ = s;
      ev_.imu(s);
    }
  }
}

void InputSequencer::deliver(const Epoch& e) {
  if (failed_) return;
  std::optional<StreamUpdate> u;
  double step_ms = 0.0;
  try {
    if (p_.fail_at_epoch >= 0 && !injected_ && e.index == size_t(p_.fail_at_epoch)) {
      injected_ = true;
      throw std::runtime_error("injected failure (fail_at_epoch " + std::to_string(p_.fail_at_epoch) + ")");
    }
    const auto t0 = std::chrono::steady_clock::now();
    u = est_->step(e);
    step_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  } catch (const std::exception& ex) {
    return recover(e, ex.what());
  }
  if (!u) return;
  // A state that is not a number is not an estimate: the estimator failed at this epoch, as if it had thrown.
  if (!isFinite(u->state)) return recover(e, "its state is not finite (" + u->status + ")");
  last_good_ = u->state;
  ++updates_;
  if (est_->keepsHistory()) {
    online_.push_back(toStamped(u->t_s, u->state.pose));
    update_ms_.push_back(u->time_ms);
    step_ms_.push_back(step_ms);
  }
  const bool lost = checkIntegrity(*u);
  if (ev_.update) ev_.update(*u, e);  // outside the try: a failing consumer is the caller's error, not the estimator's
  if (lost) reinitialise();
}

bool InputSequencer::checkIntegrity(const StreamUpdate& u) {
  integrity_active_ |= !u.innovations.empty();
  if (!integrity_active_) return false;  // an estimator that gives no innovations has no integrity verdict
  const IntegrityState before = monitor_.state();
  excludeStations(u.t_s);
  const IntegrityState now = monitor_.add(u.t_s, u.innovations);
  if (est_->keepsHistory()) integrity_rows_.push_back({u.t_s, now, monitor_.statistic()});
  rememberSuspects(monitor_.suspects());
  if (now != before && now != IntegrityState::kOk)
    note(std::string("integrity_") + toString(now),
         std::string("integrity ") + toString(now) + " at t=" + std::to_string(u.t_s) + ": " + monitor_.reason());
  return now == IntegrityState::kLost && p_.reinit_on_lost && p_.init.mode == "auto" && make_;
}

void InputSequencer::rememberSuspects(const std::vector<int>& ids) {
  for (const int id : ids)
    if (std::find(suspects_ever_.begin(), suspects_ever_.end(), id) == suspects_ever_.end()) suspects_ever_.push_back(id);
}

void InputSequencer::reinitialise() {
  if (!last_good_) return;
  const NavState from = *last_good_;
  const std::string why = "integrity lost at t=" + std::to_string(from.t_s) + " (" + monitor_.reason() +
                          "): re-initialising from the ranges";
  reset(why, true);
  reinit_from_ = from;
  reinit_since_t_ = from.t_s;
}

void InputSequencer::recover(const Epoch& e, const std::string& what) {
  ++errors_;
  last_error_ = "epoch at t=" + std::to_string(e.t_s) + ": " + what;
  const bool can = make_ && int(errors_) <= p_.max_recoveries && last_good_;
  if (ev_.warn)
    ev_.warn("estimator " + est_->name() + " failed at " + last_error_ + " (" + std::to_string(errors_) +
             " failure(s)); " + (can ? "restarting it from the last good state" : "giving up"));
  // Keep what was computed: the failed estimator's trajectory and faults.
  try {
    archiveCurrent();
  } catch (const std::exception&) {
  }
  for (const auto& kv : est_->faults().counts())
    for (size_t i = 0; i < kv.second; ++i) archived_faults_.add(kv.first);
  restarted_ = true;  // the next estimator starts at a restart point
  if (!can) {
    failed_ = true;
    return;
  }
  // Restart at this epoch from the last good state, carried forward at constant velocity.
  NavState x0 = *last_good_;
  x0.pose.p_body_in_world += x0.v_world * (e.t_s - x0.t_s);
  x0.t_s = e.t_s;
  try {
    est_ = fresh();
    est_->initialize(x0);
    grid_->rebase(e.index);
    last_good_ = x0;
  } catch (const std::exception& ex) {
    last_error_ += std::string("; restart failed: ") + ex.what();
    failed_ = true;
  }
}

void InputSequencer::setPose(const Pose3& pose, const std::string& why) {
  if (!pose.p_body_in_world.allFinite() || !pose.R_world_body.allFinite())
    throw std::invalid_argument("setPose: the pose is not finite");
  if (failed_) throw std::invalid_argument("setPose: the estimator has given up");
  NavState x;
  if (last_good_) x = *last_good_;
  x.pose = pose;
  reset(why, true);
  forced_init_ = x;
}

void InputSequencer::restart(const std::string& why) {
  if (failed_) throw std::invalid_argument("restart: the estimator has given up");
  reset(why, true);
  forced_init_.reset();
}

void InputSequencer::finish() {
  if (!est_->initialized() || failed_) return;
  release(true);
  try {
    est_->finish();
  } catch (const std::exception& ex) {
    ++errors_;
    last_error_ = std::string("final refinement: ") + ex.what();
    if (ev_.warn) ev_.warn("estimator " + est_->name() + " failed in finish(): " + ex.what());
  }
}

std::vector<NavState> InputSequencer::trajectory() const {
  std::vector<NavState> out = archived_;
  if (failed_) return out;
  const auto cur = est_->trajectory();
  for (size_t i = restarted_ ? 1 : 0; i < cur.size(); ++i) out.push_back(cur[i]);
  return out;
}

void InputSequencer::archiveCurrent() {
  // After a recovery an estimator's first state is its restart point (the last good state carried forward), not an
  // estimate: left out, as trajectory() leaves out the current one's. An estimator that went to NaN before it
  // failed leaves its NaN out.
  const auto cur = est_->trajectory();
  for (size_t i = restarted_ ? 1 : 0; i < cur.size(); ++i)
    if (isFinite(cur[i])) archived_.push_back(cur[i]);
}

std::map<std::string, size_t> InputSequencer::rejected() const {
  std::map<std::string, size_t> out = grid_->rejected().counts();
  for (const auto* c : {&est_->faults(), &archived_faults_})
    for (const auto& kv : c->counts()) out[kv.first] += kv.second;
  for (const auto& kv : own_.counts()) out["node_" + kv.first] += kv.second;  // the ROS nodes' historical names
  return out;
}

size_t InputSequencer::rejectedTotal() const {
  size_t n = 0;
  for (const auto& kv : rejected()) n += kv.second;
  return n;
}

RunRecord InputSequencer::record() const {
  RunRecord rec;
  for (const auto& s : trajectory()) rec.smoothed.push_back(toStamped(s.t_s, s.pose));
  rec.online = online_;
  rec.groundtruth = gt_all_;
  rec.update_ms = update_ms_;
  rec.step_ms = step_ms_;
  rec.rejected = rejected();
  rec.extra["errors"] = double(errors_);
  rec.extra["failed"] = failed_ ? 1.0 : 0.0;
  rec.extra["resets"] = double(resets_);
  rec.extra["ranges_late"] = double(lateRanges());
  rec.integrity = integrity_rows_;
  rec.reinitialisations = reinits_;
  rec.suspect_stations = suspects_ever_;
  rec.excluded_stations = excluded_ever_;
  rec.estimator = est_->name();
  rec.has_orientation = est_->hasOrientation();
  rec.num_nodes = rec.smoothed.size();
  rec.diagnostics = est_->diagnostics();
  for (const auto& kv : rec.diagnostics) rec.extra[est_->name() + "_" + kv.first] = kv.second;
  // The counts an estimator reports of itself (the graph's diagnostics; a filter's stay zero).
  const auto diag = [&rec](const char* key) {
    const auto it = rec.diagnostics.find(key);
    return it == rec.diagnostics.end() ? std::optional<double>() : std::optional<double>(it->second);
  };
  if (const auto v = diag("range_factors")) rec.num_range_factors = size_t(*v);
  if (const auto v = diag("refine_iterations")) rec.refine_iterations = int(*v);
  if (const auto v = diag("refine_ms")) rec.refine_ms = *v;
  if (const auto v = diag("updates_damped")) rec.updates_damped = size_t(*v);
  if (const auto v = diag("updates_failed")) rec.updates_failed = size_t(*v);
  return rec;
}

std::optional<NavState> InputSequencer::propagated() const {
  if (!est_->initialized() || failed_) return std::nullopt;
  auto x = est_->propagated(grid_->openInterval());
  if (x && last_released_) x->t_s = last_released_->t_s;
  return x;
}

}  // namespace pipeline
}  // namespace til
