/// @file fuzz_estimator_input.cpp
/// @brief libFuzzer harness: the one input path (pipeline::InputSequencer: input checks, epoch grid, IMU hold,
///        every initialisation mode with the heading search, integrity monitor and station exclusion, resets and
///        recovery) fed arbitrary interleavings of IMU samples, TOA epochs, heights, ground-truth poses, setPose
///        and restart (input_events.h), with its parameters and the estimator's grid drawn from the input.
///        The estimator is a stand-in that records what reaches it and checks the Epoch contract
///        (stream_estimator.h): consecutive indices, increasing times, IMU pieces that fit the interval and pass
///        the IMU checks, only accepted ranges and heights, sigmas floored, each on its epoch. It fails, skips an
///        update or reports outliers when the input says so. Cheap, so that inputs can be long and many; the real
///        estimators behind the same path: fuzz_estimators.cpp.
///        The input path's contract besides: bad input is rejected and counted, a failing estimator is recovered;
///        nothing is thrown, no sanitizer report, no hang, and the final trajectory has no NaN.
// -entropic=0: these harnesses reach 20-30 thousand coverage features, and libFuzzer's entropic schedule updates
// its rare-feature table for each of them on every run (a third of the time in a profile); without it the
// inputs run 1.2-1.6x faster and reach at least the same coverage in the same time (docs/results/robustness.md).
// libFuzzer options: -max_len=2048 -entropic=0
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <memory>
#include <stdexcept>
#include <vector>

#include "fuzz_util.h"
#include "input_events.h"
#include "toa_imu_localization/common/input_checks.h"
#include "toa_imu_localization/input/input_sequencer.h"

using namespace til;
using fuzz::pick;
using fuzz::require;

namespace {

/// |a - b| <= tol, up to the rounding of stamps far from zero (the grid computes t0 + k / rate and the range check
/// t0 + k * period).
bool near(double a, double b, double tol) {
  return std::abs(a - b) <= tol + 1e-9 + 1e-15 * std::max(std::abs(a), std::abs(b));
}

/// How the stand-in estimators of one input behave (read-only once the run starts: hypotheses may step on
/// threads of their own).
struct Behaviour {
  EpochGridParams grid;
  uint8_t script[8] = {};  ///< per step: fail, skip or update (with outliers), cycled from the estimator's id
  uint8_t outliers = 0;    ///< stations (bit id % 8) whose innovations are outliers when the script says so
  bool keeps_history = true, concurrent = true, finish_throws = false;
};

class Recorder : public StreamEstimator {
 public:
  Recorder(const Behaviour& b, int id) : b_(b), id_(id) {
    for (const auto& s : b.grid.base_stations) stations_[s.id] = s.p_in_world;
  }
  std::string name() const override { return "recorder"; }
  EpochGridParams gridParams() const override { return b_.grid; }
  bool initialized() const override { return initialized_; }
  bool keepsHistory() const override { return b_.keeps_history; }
  bool stepsConcurrently() const override { return b_.concurrent; }
  std::vector<NavState> trajectory() const override { return traj_; }

  void initialize(const NavState& x0) override {
    require(!initialized_, "an estimator initialised twice");
    if (!isFinite(x0))
      std::fprintf(stderr, "initial state: t %g p %g %g %g v %g %g %g R(0,0) %g bias(0) %g\n", x0.t_s,
                   x0.pose.p_body_in_world.x(), x0.pose.p_body_in_world.y(), x0.pose.p_body_in_world.z(),
                   x0.v_world.x(), x0.v_world.y(), x0.v_world.z(), x0.pose.R_world_body(0, 0), x0.bias(0));
    require(isFinite(x0), "a non-finite initial state");
    const Mat3& R = x0.pose.R_world_body;
    require((R.transpose() * R - Mat3::Identity()).norm() < 1e-6 && R.determinant() > 0.0,
            "an initial attitude that is not a rotation");
    initialized_ = true;
    traj_.push_back(x0);
    times_.push_back(x0.t_s);
  }

  std::optional<StreamUpdate> step(const Epoch& e) override {
    require(initialized_, "step before initialize");
    require(e.index == times_.size(), "epoch index not the next one (epoch 0 is the initial state)");
    const double t_prev = times_.back();
    require(std::isfinite(e.t_s) && e.t_s > t_prev, "epoch time not after the previous epoch");
    times_.push_back(e.t_s);
    // The IMU pieces of (t_{k-1}, t_k]: each a sample that passed the IMU checks; together the interval, less
    // before the first sample at the start.
    double sum = 0.0;
    for (const auto& p : e.imu) {
      require(std::isfinite(p.dt_s) && p.dt_s > 0.0, "an IMU piece of no or non-finite length");
      ImuSample s;
      s.gyro_radps = p.gyro;
      s.acc_mps2 = p.acc;
      std::string detail;
      require(!imuRejection(s, std::nullopt, &detail), "an IMU piece of a rejected sample");
      sum += p.dt_s;
    }
    const double interval = e.t_s - t_prev;
    const double eps = 1e-9 + 4.5e-16 * std::abs(e.t_s) * double(e.imu.size() + 2);
    require(sum <= interval + eps, "IMU pieces longer than the epoch interval");
    if (e.index >= 2) require(sum >= interval - eps, "IMU pieces shorter than the epoch interval");
    const double tol = b_.grid.range_time_tolerance_s;
    for (const auto& r : e.ranges) {
      checkRange(r);
      require(near(r.t_s, e.t_s, tol), "a range attached to an epoch it is not within the tolerance of");
    }
    for (const auto& kr : e.late) {
      checkRange(kr.second);
      require(kr.first < e.index, "a late range for an epoch not yet handed over");
      require(kr.first >= times_.size() || near(kr.second.t_s, times_[kr.first], tol),
              "a late range attached to the wrong epoch");
    }
    const bool heights = b_.grid.max_height_range_m > 0.0;
    require(heights || (e.heights.empty() && e.late_heights.empty()), "heights for an estimator that uses none");
    for (const auto& h : e.heights) {
      checkHeight(h);
      require(near(h.t_s, e.t_s, tol), "a height attached to an epoch it is not within the tolerance of");
    }
    for (const auto& kh : e.late_heights) {
      checkHeight(kh.second);
      require(kh.first < e.index, "a late height for an epoch not yet handed over");
    }

    const uint8_t c = b_.script[(size_t(id_) + n_++) % 8];
    // 0 (the seeds' bytes): an ordinary update.
    if (c % 16 == 15) throw std::runtime_error("recorder: failure on purpose");
    if (c % 16 == 14) return std::nullopt;
    if (c % 16 == 13) fault("recorder_fault", "on purpose");
    StreamUpdate u;
    u.epoch = e.index;
    u.t_s = e.t_s;
    u.state = traj_.front();
    u.state.t_s = e.t_s;
    // A small drift, different per estimator (the heading search's hypotheses then differ and merge or not).
    u.state.pose.p_body_in_world += Vec3(0.01 * double(c >> 4), 0.002 * double(id_ % 5), 0.0) * double(e.index);
    u.num_ranges = e.ranges.size();
    for (const auto& r : e.ranges) {
      RangeInnovation in;
      in.bs_id = r.bs_id;
      in.ref_bs_id = r.ref_bs_id;
      in.z = (c & 0x80) && ((b_.outliers >> (r.bs_id % 8)) & 1) ? 8.0 : 0.5 * double(c % 4) - 0.7;
      in.used = c % 16 != 12;
      u.innovations.push_back(in);
    }
    traj_.push_back(u.state);
    return u;
  }

  void finish() override {
    if (b_.finish_throws) throw std::runtime_error("recorder: finish failure on purpose");
  }

 private:
  void checkRange(const RangeMeasurement& r) const {
    require(stations_.count(r.bs_id) > 0, "a range to an unknown station");
    require((b_.grid.accepted_types & measurementTypeBit(r.type)) != 0, "a range of a type not accepted");
    if (r.type == MeasurementType::kTdoa)
      require(stations_.count(r.ref_bs_id) > 0 && r.ref_bs_id != r.bs_id, "a TDOA with a bad reference station");
    require(r.detected && std::isfinite(r.range_m) && std::isfinite(r.t_s), "an undetected or non-finite range");
    const bool distance = r.type == MeasurementType::kToa || r.type == MeasurementType::kRtt;
    if (distance) require(r.range_m >= 0.0, "a negative distance");
    if (distance || r.type == MeasurementType::kTdoa)
      require(std::abs(r.range_m) <= b_.grid.max_range_m, "a range beyond max_range_m");
    require(r.sigma_m >= b_.grid.range_sigma_floor_m, "a range sigma below the floor");
  }
  void checkHeight(const HeightMeasurement& h) const {
    require(std::isfinite(h.t_s) && std::isfinite(h.range_m) && h.range_m >= 0.0 &&
                h.range_m <= b_.grid.max_height_range_m && h.sigma_m > 0.0,
            "a height that is not valid");
  }

  const Behaviour& b_;
  const int id_;
  std::map<int, Vec3> stations_;
  bool initialized_ = false;
  size_t n_ = 0;
  std::vector<NavState> traj_;
  std::vector<double> times_;  // of each epoch handed over, by index
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::Bytes in(data, size);
  // Five stations (the fewest at which one can be left out), 0 and 6 unknown.
  static const std::vector<BaseStation> kStations = {
      {1, Vec3(-5, -5, 1)}, {2, Vec3(5, -5, 3)}, {3, Vec3(5, 5, 1.5)}, {4, Vec3(-5, 5, 4)}, {5, Vec3(0, 0, 6)}};

  // The parameters: each byte picks one of a few values, the first the default.
  Behaviour b;
  b.grid.base_stations = kStations;
  const double rates[] = {10.0, 5.0, 20.0, 50.0};
  b.grid.rate_hz = pick(in, rates);
  // Below half the period, so that each range belongs to one epoch.
  const double tolerances[] = {0.0026, 0.0, 0.004, 0.009};
  b.grid.range_time_tolerance_s = pick(in, tolerances);
  const double floors[] = {0.01, 0.0, 0.5};
  b.grid.range_sigma_floor_m = pick(in, floors);
  const double max_ranges[] = {1000.0, 20.0};
  b.grid.max_range_m = pick(in, max_ranges);
  const double gaps[] = {0.1, 0.02, 1.0};
  b.grid.max_imu_gap_s = pick(in, gaps);
  const MeasurementTypeSet types[] = {kRangeTypes, measurementTypeBit(MeasurementType::kToa), 0xFu};
  b.grid.accepted_types = pick(in, types);
  const double heights[] = {0.0, 10.0};
  b.grid.max_height_range_m = pick(in, heights);
  if (in.u8() % 2) b.grid.lever_arm_body_m = Vec3(0.1, 0.0, -0.05);
  for (auto& c : b.script) c = in.u8();
  b.outliers = in.u8();
  const uint8_t flags = in.u8();
  b.keeps_history = !(flags & 1);
  b.concurrent = !(flags & 2);
  b.finish_throws = (flags & 0x1C) == 0x1C;

  pipeline::SequencerParams sp;
  const char* modes[] = {"ground_truth", "config", "static_imu", "auto"};
  sp.init.mode = pick(in, modes);
  sp.init.heading_hypotheses = 1 + in.u8() % 4;
  // Mostly in turn: a pool of threads per input costs more than the rest of it.
  sp.init.heading_threads = in.u8() % 8 == 7 ? 2 : 1;
  sp.init.heading_prune = !(flags & 0x20);
  const double windows[] = {1.0, 0.2};
  sp.init.static_window_s = sp.reinit_window_s = pick(in, windows);
  const double toa_rates[] = {5.0, 10.0, 2.5};
  sp.toa_rate_hz = pick(in, toa_rates);
  const double waits[] = {0.3, 0.0, 0.05};
  sp.toa_wait_s = pick(in, waits);
  const double extras[] = {0.0, 0.01};
  sp.toa_hold_extra_s = pick(in, extras);
  const double jumps[] = {1.0, 0.2};
  sp.reset_on_time_jump_s = pick(in, jumps);
  const double bridges[] = {10.0, 0.5};
  sp.max_imu_bridge_s = pick(in, bridges);
  const int recoveries[] = {10, 0, 2};
  sp.max_recoveries = pick(in, recoveries);
  sp.reinit_on_lost = !(flags & 0x40);
  sp.integrity.exclude_stations = !(flags & 0x80);
  const double windows_s[] = {1.0, 0.3};
  sp.integrity.window_s = sp.integrity.station_window_s = pick(in, windows_s);
  const size_t mins[] = {15, 3};
  sp.integrity.station_min = pick(in, mins);
  if (in.u8() % 4 == 3) sp.range_bias_m[2] = 0.3;
  const bool with_gt = sp.init.mode == "ground_truth" || in.u8() % 2 == 0;

  int made = 0;
  pipeline::SequencerEvents ev;
  ev.initialized = [](const NavState& x0) { require(isFinite(x0), "initialized with a non-finite state"); };
  ev.update = [](const StreamUpdate& u, const Epoch& e) { require(u.epoch == e.index, "an update of another epoch"); };
  ev.warn = [](const std::string& w) { require(!w.empty(), "an empty warning"); };
  try {
    pipeline::InputSequencer seq(sp, [&] { return std::make_shared<Recorder>(b, made++); }, ev);
    fuzz::FeedOptions o;
    o.max_events = 2000;
    o.operations = true;
    o.stations = kStations;
    o.truth = Vec3(in.number(4.0), in.number(4.0), 1.0 + in.number(1.0));
    o.ground_truth = with_gt;
    feed(in, seq, o);
    seq.finish();
    for (const auto& s : seq.trajectory()) require(isFinite(s), "a non-finite state in the final trajectory");
    (void)seq.record();
  } catch (const std::exception& ex) {
    // The input path's contract: bad samples and ranges are rejected and counted, never thrown.
    std::fprintf(stderr, "exception from the input path: %s\n", ex.what());
    std::abort();
  }
  return 0;
}
