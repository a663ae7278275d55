/// @file stream_estimator.h
/// @brief The common face of every estimator that consumes the IMU + range stream: the factor-graph estimator
///        (pipeline::GraphStreamEstimator) and the baselines (particle filter, ESKF, multilateration). They do not
///        sequence input themselves: pipeline::InputSequencer checks the raw input, cuts the IMU stream at the epoch
///        grid the estimator asks for (gridParams()), and hands over one Epoch at a time. Header-only, in common so
///        that baseline (below pipeline) implements it.
#pragma once

#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "toa_imu_localization/common/nav_state.h"
#include "toa_imu_localization/common/reject_counter.h"
#include "toa_imu_localization/common/types.h"

namespace til {

/// The epoch grid and input checks an estimator wants (pipeline::InputSequencer applies them).
struct EpochGridParams {
  double rate_hz = 10.0;                   ///< epochs per second, grid t0 + k / rate_hz
  double range_time_tolerance_s = 0.0026;  ///< max |t_range - t_epoch| to attach a range [s]
  double range_sigma_floor_m = 0.01;       ///< ranges with a smaller (or missing) sigma get this one [m]
  double max_range_m = 1000.0;             ///< ranges beyond this are rejected as implausible [m]
  double max_imu_gap_s = 0.1;              ///< an IMU gap longer than this is counted (and bridged) [s]
  std::vector<BaseStation> base_stations;  ///< known stations (a range to another id is rejected)
  /// Measurement types the estimator models (a range of another type is rejected: range_type_unsupported).
  MeasurementTypeSet accepted_types = kRangeTypes;
  /// Downward ranges accepted in [0, max_height_range_m] (others: height_invalid); 0: the estimator uses none
  /// (they are not counted then) [m].
  double max_height_range_m = 0.0;
  /// Body-to-antenna offset the estimator models [m] (the self-initialisation turns a range fix of the antenna
  /// into the body's position with it).
  Vec3 lever_arm_body_m = Vec3::Zero();
  /// Every problem found; rate_key names the rate (node_rate_hz, epoch_rate_hz), period its period in messages.
  std::vector<std::string> validate(const std::string& rate_key = "epoch_rate_hz",
                                    const std::string& period = "epoch") const;
};

/// What the sequencer hands an estimator per epoch k > 0 (epoch 0 is the initial state).
struct Epoch {
  size_t index = 0;
  double t_s = 0.0;
  std::vector<ImuPiece> imu;                ///< the IMU pieces of (t_{k-1}, t_k], in order
  std::vector<RangeMeasurement> ranges;     ///< the accepted ranges of epoch k (sigma floored)
  /// Accepted ranges that arrived after their epoch had been handed over: (epoch index, range). The graph attaches
  /// them to their node; a filter cannot go back and counts them (range_too_late; epoch 0: unused at the start).
  std::vector<std::pair<size_t, RangeMeasurement>> late;
  /// Downward ranges to the floor within range_time_tolerance_s of the epoch (estimators without a height model
  /// ignore them).
  std::vector<HeightMeasurement> heights;
  /// Downward ranges that arrived after their epoch had been handed over: (epoch index, measurement).
  std::vector<std::pair<size_t, HeightMeasurement>> late_heights;
};

/// One range's innovation against the estimator's prediction, before it was used: z = (measured - predicted) /
/// sqrt(predicted variance + sigma^2), the normalised innovation (estimation/integrity.h reads them).
struct RangeInnovation {
  int bs_id = 0;
  int ref_bs_id = 0;   ///< the reference station of a TDOA (0 otherwise)
  double z = 0.0;
  bool used = true;    ///< false: the innovation gate left it out
};

/// Prior standard deviations of an initial state (what the self-initialisation knows): attitude in the body
/// tangent (x, y: roll and pitch; z: heading, for a vehicle near level) [rad], position [m], velocity [m/s].
struct InitialSigmas {
  Vec3 rot_rad = Vec3::Constant(0.01);
  Vec3 pos_m = Vec3::Constant(0.01);
  double vel_mps = 0.01;
  /// Prior std of the initial gyro bias [rad/s]; 0: the estimator's own (EstimatorParams::prior_bias_gyro_sigma).
  double gyro_bias_radps = 0.0;
};

/// One output of an estimator: its state at an epoch right after processing it (the online estimate).
struct StreamUpdate {
  size_t epoch = 0;
  double t_s = 0.0;
  NavState state;
  double time_ms = 0.0;     ///< compute time of this update (propagation over the interval + measurement update)
  size_t num_ranges = 0;    ///< ranges used by this update
  std::string status = "ok";
  /// The normalised innovations of this epoch's ranges (empty when the estimator does not compute them).
  std::vector<RangeInnovation> innovations;
};

class StreamEstimator {
 public:
  virtual ~StreamEstimator() = default;
  /// Short name: graph, pf, eskf, multilateration.
  virtual std::string name() const = 0;
  /// The grid and checks the sequencer applies for this estimator.
  virtual EpochGridParams gridParams() const = 0;
  /// Start at x0 (epoch 0 at x0.t_s).
  virtual void initialize(const NavState& x0) = 0;
  /// Start at x0 with these prior standard deviations (an estimator without such priors ignores them).
  virtual void initializeWith(const NavState& x0, const InitialSigmas& s) {
    (void)s;
    initialize(x0);
  }
  virtual bool initialized() const = 0;
  /// Process one epoch; nothing if the estimator has no estimate at it (a failed multilateration fix). May throw
  /// (a numerical failure): the sequencer counts it and restarts a fresh estimator from the last good state.
  virtual std::optional<StreamUpdate> step(const Epoch& e) = 0;
  /// End of the stream: final refinement (graph), nothing for filters.
  virtual void finish() {}
  /// The final trajectory: the smoothed one for the graph, the filter's own (= online) estimates for the others.
  virtual std::vector<NavState> trajectory() const = 0;
  /// The newest estimate carried forward over the IMU pieces received since the last epoch (IMU-rate odometry);
  /// by default the newest estimate itself.
  virtual std::optional<NavState> propagated(const std::vector<ImuPiece>& since_last_epoch) const {
    (void)since_last_epoch;
    const auto t = trajectory();
    if (t.empty()) return std::nullopt;
    return t.back();
  }
  /// Covariance of the newest pose in the tangent [dtheta_body, dp_world] (6x6; empty if not estimated).
  virtual MatX poseCovariance() const { return MatX(); }
  /// Joint covariance of the newest pose and world velocity, 9x9 in [dtheta_body, dp_world, dv_world] (empty if
  /// not estimated): the anchor of the IMU-rate odometry (estimation/imu_odometry.h).
  virtual MatX poseVelocityCovariance() const { return MatX(); }
  /// Covariance of the newest world velocity (NaN if not estimated).
  virtual Mat3 velocityCovariance() const { return Mat3::Constant(std::numeric_limits<double>::quiet_NaN()); }
  /// False when the estimator has no attitude (multilateration): rotation metrics are not applicable.
  virtual bool hasOrientation() const { return true; }
  /// False when the run keeps no per-update history (the graph's keep_history off, in bounded mode): the input
  /// path then keeps none either (InputSequencer: no online estimates, update times, integrity rows or ground
  /// truth received), so that memory stays bounded over any flight length.
  virtual bool keepsHistory() const { return true; }
  /// False when two instances must not step at the same time on different threads (they share global state: the
  /// particle filter, MRPT's process-wide random generator); a heading search then steps its hypotheses in turn.
  virtual bool stepsConcurrently() const { return true; }
  /// Faults the estimator detected itself, by reason (input rejections are the sequencer's).
  const RejectCounter& faults() const { return faults_; }
  /// Estimator-specific numbers for the report (e.g. particle count, weight collapses, failed fixes).
  virtual std::map<std::string, double> diagnostics() const { return {}; }
  /// The estimator that gives the outputs (a search over hypotheses: its current best; otherwise this one).
  virtual StreamEstimator& active() { return *this; }
  virtual const StreamEstimator& active() const { return *this; }
  /// True before initialize(): the estimator is one hypothesis of a heading search (heading_search.h); false:
  /// the search kept it. While a hypothesis turns, its whole trajectory moves: a graph then relinearises all of
  /// it (its maximum reach waits for the decision).
  virtual void setSearching(bool) {}
  /// Rate-limited warnings (RejectCounter::add decides).
  void setWarningHandler(std::function<void(const std::string&)> h) { warn_ = std::move(h); }

 protected:
  /// Count a fault and warn (rate-limited).
  void fault(const std::string& reason, const std::string& detail) {
    if (faults_.add(reason) && warn_)
      warn_(name() + ": " + reason + " (" + std::to_string(faults_.count(reason)) + " so far): " + detail);
  }
  std::function<void(const std::string&)> warn_;
  RejectCounter faults_;
};

}  // namespace til
