/// @file async_sequencer.h
/// @brief The real-time input path, ROS-free: an InputSequencer (with its estimator) run by a worker thread, fed
///        through a queue, and an ImuOdometry on the input thread that answers every IMU sample at once.
///
/// Ownership:
///  - the input thread (one thread: the ROS node's callbacks) calls addImu / addRanges / addHeight / addGroundTruth /
///    post and
///    owns the ImuOdometry; addImu takes a pending anchor, propagates to the sample, queues the sample and returns;
///    it never waits for the estimator;
///  - the worker thread owns the InputSequencer: it takes the queue in order, feeds the sequencer (holding
///    seqMutex() for each item) and, after each update (and the initialisation), leaves the new anchor in a
///    one-slot mailbox for the input thread; SequencerEvents run on the worker thread;
///  - other threads read the sequencer through withSequencer() (under the same mutex), and anything cheap through
///    the atomics (initialized(), stopped(), queue figures).
/// The TOA wait (toa_wait_s) stays inside the sequencer: only the smoother's input waits for it. The worker tells
/// the sequencer whether the TOA stream is live (InputSequencer::setToaStreamLive: a TOA epoch was received less
/// than toa_silence_s of wall time ago): at a playback faster than the TOA source computes its epochs, they arrive
/// behind the IMU by more than toa_wait_s of IMU time, and the samples wait for them instead of going on without.
///
/// threaded = false runs the same path inline (each item processed when given, the anchor taken at the next
/// sample): the offline runner's order, deterministic.
///
/// Stop: an exception from an event (a consumer's error) or the sequencer giving up (failed()) stops the worker
/// from feeding further input (on_stop is called once, on the worker thread); finish() still drains the queue,
/// runs the sequencer's finish() (the final refinement) unless stopped, and joins the worker.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <condition_variable>
#include <deque>
#include <functional>
#include <future>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "toa_imu_localization/estimation/imu_odometry.h"
#include "toa_imu_localization/input/input_sequencer.h"

namespace til {
namespace pipeline {

struct AsyncSequencerOptions {
  bool threaded = true;
  /// Items waiting for the worker; more are dropped and counted (queueDropped; the ROS node then exits 1). 1000 s of
  /// 200 Hz IMU: a bag played faster than the worker runs is queued whole (an item is some 200 bytes: 40 MB full).
  size_t max_queue = 200000;
  /// IMU samples queued before the worker is woken for them (1: at every sample). A TOA epoch, a ground-truth pose
  /// or a call wakes it at once: the smoother's input waits for the TOA anyway, so the samples before it cost no
  /// delay, and the input thread is spared most wake-ups of the worker (each may put the worker on its CPU).
  size_t wake_after_imu = 1;
  /// Added to the worker thread's nice value (Linux; 0: none): when the CPUs are busy, the input thread's
  /// odometry goes before the smoother's updates, which only need to keep up on average.
  int worker_nice = 0;
  /// The TOA stream is live while its last epoch was received less than this long ago (wall clock) [s]; 0: never
  /// live (the sequencer's IMU-time wait alone). With toa_wait_s here, a stream that stops at 1x is released
  /// exactly as without it (the IMU-time wait ends later than the wall-clock one).
  double toa_silence_s = 0.0;
  /// While the IMU arrives faster than real time (imuFasterThanRealTime), the silence lasts at least this long
  /// [s]: at a fast playback a TOA source that shares the CPUs with the player and the estimator can pause for
  /// longer than toa_silence_s between epochs that are still on their way (at 1000x, 0.3 s of wall time is 300 s
  /// of IMU), and the samples held for them would go on without them. At real time toa_silence_s alone.
  double toa_silence_fast_s = 3.0;
  ImuOdometryParams odometry;
  std::function<void(const std::string& why)> on_stop;  ///< the worker stopped feeding input (worker thread)
};

class AsyncSequencer {
 public:
  /// As InputSequencer(p, make, events); events run on the worker thread.
  AsyncSequencer(const SequencerParams& p, InputSequencer::Factory make, SequencerEvents events,
                 const AsyncSequencerOptions& o);
  ~AsyncSequencer();
  AsyncSequencer(const AsyncSequencer&) = delete;
  AsyncSequencer& operator=(const AsyncSequencer&) = delete;

  // --- input thread
  /// The odometry at s (nothing before the first anchor or for a rejected sample); s is queued for the worker.
  std::optional<OdometryOutput> addImu(const ImuSample& s);
  void addRanges(double stamp_s, std::vector<RangeMeasurement> ranges);
  /// A downward range (InputSequencer::addHeight), in its order among the other inputs.
  void addHeight(const HeightMeasurement& h);
  void addGroundTruth(const StampedPose& p);
  /// Run f on the worker with the sequencer, after every item queued before (e.g. an operation service). The
  /// future holds f's exception, if any. After finish(), f runs at once on the calling thread.
  std::future<void> post(std::function<void(InputSequencer&)> f);
  const ImuOdometry& odometry() const { return odo_; }

  // --- any thread but the worker
  /// Drain the queue, let the sequencer finish (final refinement) unless stopped, join the worker. Idempotent.
  void finish();
  /// f(sequencer) under the sequencer's mutex (never from inside an event: the worker holds it there).
  template <class F>
  auto withSequencer(F&& f) {
    std::lock_guard<std::mutex> l(seq_mu_);
    return f(*seq_);
  }
  bool initialized() const { return initialized_.load(); }
  bool stopped() const { return stopped_.load(); }
  bool finished() const { return finished_.load(); }
  size_t queueDropped() const { return dropped_.load(); }
  size_t queueMax() const { return queue_max_.load(); }
  /// Items the worker has finished (inputs, dropped ones excepted, and calls).
  size_t processed() const { return processed_.load(); }
  /// Whether the IMU stamps advanced more than 1.5x as fast as the wall clock over the last half second of wall
  /// time, or the last second of IMU time where that came first (a playback faster than real time); false until
  /// then, and always when not threaded.
  bool imuFasterThanRealTime() const { return pace_.load() == 1; }
  /// Whether it advanced at most 1.5x as fast (real time) over that half second; false until then.
  bool imuAtRealTime() const { return pace_.load() == 0; }
  /// Why the worker stopped ("" if it did not).
  std::string stopReason() const;
  /// Worker thread only (inside events or post()), or after finish(): the sequencer without the lock.
  InputSequencer& sequencer() { return *seq_; }
  const InputSequencer& sequencer() const { return *seq_; }

 private:
  struct Item {
    enum Kind { kImu, kToa, kHeight, kGt, kCall } kind = kImu;
    ImuSample imu;
    HeightMeasurement height;
    double t_s = 0.0;
    std::vector<RangeMeasurement> ranges;
    bool fast = false;  // kImu: the pace when it arrived (imuFasterThanRealTime)
    StampedPose gt;
    std::function<void(InputSequencer&)> fn;
    std::shared_ptr<std::promise<void>> done;
  };
  void push(Item&& it);
  void process(Item& it);
  void run();
  void stop(const std::string& why);
  void postAnchor(std::optional<OdometryAnchor> a);
  /// Worker, under seq_mu_: tell the sequencer whether the TOA stream is live now (toa_silence_s).
  void updateToaLive();
  /// When the live TOA stream turns silent unless another epoch comes (worker; time_point::max(): not live).
  std::chrono::steady_clock::time_point toaSilentAt() const;

  AsyncSequencerOptions o_;
  std::unique_ptr<InputSequencer> seq_;
  std::mutex seq_mu_;
  // Queue to the worker.
  std::mutex q_mu_;
  std::condition_variable q_cv_;
  std::deque<Item> q_;
  bool closing_ = false;
  size_t unwoken_ = 0;  // IMU samples queued since the worker was last woken
  std::thread worker_;
  // Anchor mailbox to the input thread: has_ = a new anchor (or a clear, when anchor_ is empty) is waiting.
  std::mutex a_mu_;
  bool a_has_ = false;
  std::optional<OdometryAnchor> a_;
  // Input thread.
  ImuOdometry odo_;
  void measurePace(double imu_t);
  std::chrono::steady_clock::time_point pace_wall_{};
  double pace_imu_t_ = 0.0;
  bool pace_started_ = false;
  std::atomic<int> pace_{-1};  // -1: not measured yet, 0: real time, 1: faster
  bool seq_fast_ = false;  // worker: what the sequencer was last told (InputSequencer::setFastPlayback)
  // Shared flags.
  std::atomic<bool> initialized_{false}, stopped_{false}, finished_{false};
  std::atomic<size_t> dropped_{0}, queue_max_{0}, processed_{0};
  std::atomic<int64_t> last_toa_ns_{-1};  // steady clock of the last TOA epoch received (-1: none yet)
  bool toa_live_ = false;                 // worker: what the sequencer was last told
  mutable std::mutex stop_mu_;
  std::string stop_reason_;
  std::mutex finish_mu_;
};

}  // namespace pipeline
}  // namespace til
