#include "toa_imu_localization/input/async_sequencer.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <stdexcept>

#ifdef __linux__
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif

namespace til {
namespace pipeline {

AsyncSequencer::AsyncSequencer(const SequencerParams& p, InputSequencer::Factory make, SequencerEvents ev,
                               const AsyncSequencerOptions& o)
    : o_(o), odo_(o.odometry) {
  // The anchor follows the estimator: its initial state, each update's newest node; a reset clears it.
  auto user_init = ev.initialized;
  ev.initialized = [this, user_init](const NavState& x0) {
    initialized_ = true;
    postAnchor(anchorOf(seq_->estimator(), x0));
    if (user_init) user_init(x0);
  };
  auto user_update = ev.update;
  ev.update = [this, user_update](const StreamUpdate& u, const Epoch& e) {
    postAnchor(anchorOf(seq_->estimator(), u.state));
    if (user_update) user_update(u, e);
  };
  auto user_reset = ev.reset;
  ev.reset = [this, user_reset](const std::string& why) {
    initialized_ = false;
    postAnchor(std::nullopt);
    if (user_reset) user_reset(why);
  };
  seq_ = std::make_unique<InputSequencer>(p, std::move(make), std::move(ev));
  if (o_.threaded) worker_ = std::thread([this] { run(); });
}

AsyncSequencer::~AsyncSequencer() {
  try {
    finish();
  } catch (...) {
  }
}

void AsyncSequencer::postAnchor(std::optional<OdometryAnchor> a) {
  std::lock_guard<std::mutex> l(a_mu_);
  a_ = std::move(a);
  a_has_ = true;
}

std::optional<OdometryOutput> AsyncSequencer::addImu(const ImuSample& s) {
  {
    std::optional<OdometryAnchor> a;
    bool has = false;
    {
      std::lock_guard<std::mutex> l(a_mu_);
      if (a_has_) {
        has = true;
        a = std::move(a_);
        a_.reset();
        a_has_ = false;
      }
    }
    if (has) {
      if (a) odo_.offer(*a);
      else odo_.clear();
    }
  }
  auto out = odo_.addImu(s);
  if (o_.threaded) measurePace(s.t_s);
  Item it;
  it.kind = Item::kImu;
  it.imu = s;
  it.fast = pace_.load() == 1;
  push(std::move(it));
  return out;
}

namespace {
// The IMU arrives at real time while its stamps advance at most this much faster than the wall clock, measured
// over windows of this much wall time, or of this much IMU time where that comes first (a fast playback is told
// at once: at 1000x a 30 s bag takes some tens of milliseconds).
constexpr double kRealTimePace = 1.5;
constexpr double kPaceWindowS = 0.5;
constexpr double kPaceWindowImuS = 1.0;
}  // namespace

void AsyncSequencer::measurePace(double imu_t) {
  if (!std::isfinite(imu_t)) return;  // no time of a flight: the sequencer counts it
  const auto now = std::chrono::steady_clock::now();
  if (!pace_started_ || imu_t < pace_imu_t_) {  // the first sample, or the bag started again
    pace_started_ = true;
    pace_wall_ = now;
    pace_imu_t_ = imu_t;
    return;
  }
  const double dw = std::chrono::duration<double>(now - pace_wall_).count();
  if (dw < kPaceWindowS && imu_t - pace_imu_t_ < kPaceWindowImuS) return;
  pace_ = (imu_t - pace_imu_t_) > kRealTimePace * dw ? 1 : 0;
  pace_wall_ = now;
  pace_imu_t_ = imu_t;
}

void AsyncSequencer::addRanges(double t, std::vector<RangeMeasurement> ranges) {
  last_toa_ns_ = std::chrono::duration_cast<std::chrono::nanoseconds>(
                     std::chrono::steady_clock::now().time_since_epoch()).count();
  Item it;
  it.kind = Item::kToa;
  it.t_s = t;
  it.ranges = std::move(ranges);
  push(std::move(it));
}

void AsyncSequencer::addHeight(const HeightMeasurement& h) {
  Item it;
  it.kind = Item::kHeight;
  it.height = h;
  push(std::move(it));
}

void AsyncSequencer::addGroundTruth(const StampedPose& p) {
  Item it;
  it.kind = Item::kGt;
  it.gt = p;
  push(std::move(it));
}

std::future<void> AsyncSequencer::post(std::function<void(InputSequencer&)> f) {
  Item it;
  it.kind = Item::kCall;
  it.fn = std::move(f);
  it.done = std::make_shared<std::promise<void>>();
  auto fut = it.done->get_future();
  push(std::move(it));
  return fut;
}

void AsyncSequencer::push(Item&& it) {
  if (!o_.threaded || finished_) {
    // Inline (or after the worker ended: then only calls run, under the lock).
    if (finished_ && it.kind != Item::kCall) return;
    std::lock_guard<std::mutex> l(seq_mu_);
    process(it);
    return;
  }
  {
    std::lock_guard<std::mutex> l(q_mu_);
    if (closing_ && it.kind != Item::kCall) return;
    if (it.kind != Item::kCall && q_.size() >= o_.max_queue) {
      ++dropped_;
      return;
    }
    const bool imu = it.kind == Item::kImu;
    q_.push_back(std::move(it));
    if (q_.size() > queue_max_) queue_max_ = q_.size();
    if (imu && ++unwoken_ < o_.wake_after_imu) return;
    unwoken_ = 0;
  }
  q_cv_.notify_one();
}

void AsyncSequencer::stop(const std::string& why) {
  if (stopped_.exchange(true)) return;
  {
    std::lock_guard<std::mutex> l(stop_mu_);
    stop_reason_ = why;
  }
  postAnchor(std::nullopt);
  if (o_.on_stop) o_.on_stop(why);
}

std::string AsyncSequencer::stopReason() const {
  std::lock_guard<std::mutex> l(stop_mu_);
  return stop_reason_;
}

// Caller holds seq_mu_.
void AsyncSequencer::process(Item& it) {
  struct Count {  // counted when done (processed() then says the item's effects, e.g. its anchor, are in)
    std::atomic<size_t>& n;
    ~Count() { ++n; }
  } count{processed_};
  if (it.kind == Item::kCall) {
    try {
      it.fn(*seq_);
      it.done->set_value();
    } catch (...) {
      it.done->set_exception(std::current_exception());
    }
    return;
  }
  if (stopped_) return;
  try {
    if (it.kind == Item::kImu && it.fast != seq_fast_) {
      seq_fast_ = it.fast;
      seq_->setFastPlayback(it.fast);
    }
    switch (it.kind) {
      case Item::kImu: seq_->addImu(it.imu); break;
      case Item::kToa: seq_->addRanges(it.t_s, it.ranges); break;
      case Item::kHeight: seq_->addHeight(it.height); break;
      case Item::kGt: seq_->addGroundTruth(it.gt); break;
      default: break;
    }
  } catch (const std::exception& e) {
    const char* what = it.kind == Item::kImu      ? "IMU"
                       : it.kind == Item::kToa    ? "TOA"
                       : it.kind == Item::kHeight ? "downward range"
                                                  : "ground truth";
    return stop(std::string(what) + " input failed: " + e.what());
  }
  if (seq_->failed()) stop("the estimator cannot go on (" + seq_->lastError() + ")");
}

std::chrono::steady_clock::time_point AsyncSequencer::toaSilentAt() const {
  const int64_t ns = last_toa_ns_.load();
  if (!(o_.toa_silence_s > 0) || ns < 0) return std::chrono::steady_clock::time_point::max();
  const double silence = pace_.load() == 1 ? std::max(o_.toa_silence_s, o_.toa_silence_fast_s) : o_.toa_silence_s;
  return std::chrono::steady_clock::time_point(std::chrono::nanoseconds(ns)) +
         std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(silence));
}

void AsyncSequencer::updateToaLive() {
  const auto silent_at = toaSilentAt();  // max(): no live wait (off, or no TOA yet)
  const bool live = silent_at != std::chrono::steady_clock::time_point::max() && std::chrono::steady_clock::now() < silent_at;
  if (live == toa_live_) return;
  toa_live_ = live;
  if (stopped_) return;
  try {
    seq_->setToaStreamLive(live);  // going silent hands over what waited toa_wait_s: estimator updates
  } catch (const std::exception& e) {
    return stop(std::string("TOA input failed: ") + e.what());
  }
  if (seq_->failed()) stop("the estimator cannot go on (" + seq_->lastError() + ")");
}

void AsyncSequencer::run() {
#ifdef __linux__
  if (o_.worker_nice > 0) {  // per thread on Linux (setpriority of the thread id); raising it needs no privilege
    const auto tid = id_t(syscall(SYS_gettid));
    errno = 0;
    const int now = getpriority(PRIO_PROCESS, tid);
    if (errno == 0) setpriority(PRIO_PROCESS, tid, std::min(19, now + o_.worker_nice));
  }
#endif
  for (;;) {
    Item it;
    bool have = false;
    {
      std::unique_lock<std::mutex> l(q_mu_);
      // While the TOA stream is live, wake when it would turn silent: the samples held for it then go on.
      const auto wake = toa_live_ ? toaSilentAt() : std::chrono::steady_clock::time_point::max();
      const auto ready = [this] { return !q_.empty() || closing_; };
      if (wake == std::chrono::steady_clock::time_point::max()) q_cv_.wait(l, ready);
      else q_cv_.wait_until(l, wake, ready);
      if (q_.empty() && closing_) break;  // closing and drained
      if (!q_.empty()) {
        it = std::move(q_.front());
        q_.pop_front();
        have = true;
      }
    }
    std::lock_guard<std::mutex> l(seq_mu_);
    updateToaLive();
    if (have) process(it);
  }
}

void AsyncSequencer::finish() {
  std::lock_guard<std::mutex> fl(finish_mu_);
  if (finished_) return;
  if (worker_.joinable()) {
    {
      std::lock_guard<std::mutex> l(q_mu_);
      closing_ = true;
    }
    q_cv_.notify_one();
    worker_.join();
  }
  std::lock_guard<std::mutex> l(seq_mu_);
  if (!stopped_) {
    try {
      seq_->finish();
    } catch (const std::exception& e) {
      stop(std::string("finishing failed: ") + e.what());
    }
  }
  finished_ = true;
}

}  // namespace pipeline
}  // namespace til
