/// @file estimator.h
/// @brief The TOA + IMU estimator: turns an IMU stream and range measurements into the paper's factor graph
///        (nodes at a fixed rate, IMU preintegration and bias random walk between them, range factors to base
///        stations held as variables with tight priors) and runs the incremental smoother. ROS-free: the
///        estimator node, the offline runner, the tests and the benchmarks all drive this class.
///
/// Input contract: one Epoch per node after the first (common/stream_estimator.h), as pipeline::InputSequencer
/// cuts it: the IMU pieces of the interval, the ranges of the node, and late ranges for existing nodes. The input
/// checks and the node grid are the sequencer's.
#pragma once

#include <deque>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "toa_imu_localization/backend/incremental_smoother.h"
#include "toa_imu_localization/backend/preintegration.h"
#include "toa_imu_localization/backend/robust_kernel.h"
#include "toa_imu_localization/common/nav_state.h"
#include "toa_imu_localization/common/param_table.h"
#include "toa_imu_localization/common/stream_estimator.h"
#include "toa_imu_localization/common/types.h"

namespace til {
namespace pipeline {

struct EstimatorParams {
  backend::ImuNoiseParams imu;          ///< noise densities (EuRoC ADIS16448 defaults), gravity
  backend::SmootherParams smoother;     ///< relinearisation and back-substitution thresholds
  double node_rate_hz = 10.0;           ///< graph nodes per second (the paper: 10 Hz, twice the TOA rate)
  double prior_rot_sigma_rad = 0.01;    ///< prior on the first node's attitude [rad]
  double prior_pos_sigma_m = 0.01;      ///< prior on the first node's position [m]
  double prior_vel_sigma_mps = 0.01;    ///< prior on the first node's velocity [m/s]
  double prior_bias_gyro_sigma = 0.1;   ///< prior on the initial gyro bias [rad/s]
  double prior_bias_acc_sigma = 0.1;    ///< prior on the initial accel bias [m/s^2]
  double bs_prior_sigma_m = 0.001;      ///< prior on each base station position [m] (the paper: "small")
  double range_time_tolerance_s = 0.0026;  ///< max |t_range - t_node| to attach a range to a node [s]
  double range_sigma_floor_m = 0.01;    ///< ranges with a smaller (or missing) sigma get this one [m]
  double max_range_m = 1000.0;          ///< ranges beyond this are rejected as implausible [m]
  double max_imu_gap_s = 0.1;           ///< an IMU gap longer than this is counted (and bridged) [s]
  /// Over an IMU gap the held sample is integrated with these densities (the unknown motion meanwhile), so that
  /// the IMU factor's covariance grows with the gap instead of claiming the sensor's accuracy.
  double imu_gap_gyro_noise_density = 0.5;  ///< [rad/s/sqrt(Hz)]
  double imu_gap_acc_noise_density = 1.0;   ///< [m/s^2/sqrt(Hz)]
  /// Outlier protection, on by default: a Huber kernel at 3 sigma and a 6-sigma innovation gate (README, "Outlier
  /// protection"). A 4-sigma gate is tighter on outliers but locks out valid paper-mode ranges with 4 mmMAGIC BSs
  /// (5 m ATE instead of 0.19 m on every seed); at 6 sigma the paper's sweep is as without protection or better.
  std::string range_robust_kernel = "huber";  ///< none | huber | cauchy
  double range_robust_threshold = 3.0;  ///< kernel threshold in sigmas
  /// Innovation gate: a range whose residual against the IMU prediction of its node exceeds this many standard
  /// deviations of the predicted range (the newest node's marginal covariance, carried over the interval, plus the
  /// range's own sigma) is not used (0: no gate). If every range of gate_reopen_epochs epochs in a row is gated,
  /// the gate stays open for the next gate_reopen_epochs epochs, so that a wrong estimate cannot lock them out.
  double range_gate_sigmas = 6.0;
  int range_gate_reopen_epochs = 10;
  Vec3 lever_arm_body_m = Vec3::Zero(); ///< body-to-antenna offset [m]
  std::vector<BaseStation> base_stations;  ///< the deployment's positions (positionsOf(loadStations(file))); required
  /// Every problem found (empty when valid).
  std::vector<std::string> validate() const;
  /// The node grid and input checks (for the sequencer).
  EpochGridParams grid() const;
  /// The settable fields (ROS parameters and offline settings); base_stations are set apart.
  ParamTable table();
};

/// What one graph update did.
struct NodeUpdate {
  size_t node = 0;
  double t_s = 0.0;
  size_t num_ranges = 0;
  backend::UpdateResult result;
  double time_ms = 0.0;  ///< graph construction + update + reading the newest estimate [ms]
  NavState newest;       ///< estimate of the new node right after the update (the online estimate)
};

class Estimator {
 public:
  explicit Estimator(const EstimatorParams& params);

  /// Start at t0 with the given state as prior mean (the paper: the first ground-truth pose and velocity).
  void initialize(const NavState& x0);
  bool initialized() const { return initialized_; }
  /// The state given to initialize() (the prior mean of node 0).
  const NavState& initialState() const { return initial_; }

  /// Create the node of epoch e (e.index must be numNodes()): IMU factor over e.imu, its ranges, and the late
  /// ranges of e attached to their (existing) nodes. Returns the update.
  NodeUpdate addEpoch(const Epoch& e);

  /// Exact solution of the current linear system for every node (a full back-substitution, O(nodes)); call
  /// before reading smoothed() when the final MAP estimate matters more than the update time.
  void solveFull() { smoother_.backsubstituteAll(); }
  /// Smoothed estimate of every node so far.
  std::vector<NavState> smoothed() const;
  /// The newest node's estimate propagated over the IMU pieces received since (IMU-rate odometry).
  std::optional<NavState> propagated(const std::vector<ImuPiece>& since_newest) const;
  /// Marginal covariance of the newest node's pose, 6x6 in the tangent [dtheta, dp] (empty before init).
  MatX newestPoseCovariance() const;
  /// Joint marginal covariance of the newest node's pose and velocity, 9x9 in [dtheta, dp, dv] (empty before init).
  MatX newestPoseVelocityCovariance() const;

  const backend::IncrementalSmoother& smoother() const { return smoother_; }
  backend::IncrementalSmoother& smoother() { return smoother_; }
  const EstimatorParams& params() const { return params_; }
  /// Runtime reconfiguration: takes the range robust kernel and its threshold, the innovation gate
  /// (range_gate_sigmas) and the smoother's relinearisation threshold from p; every other field of p is ignored.
  /// The kernel applies to range factors added from now on (factors already in the graph keep theirs). Throws
  /// std::invalid_argument naming every bad field (EstimatorParams::validate() on the result), and then changes
  /// nothing.
  void retune(const EstimatorParams& p);
  size_t numNodes() const { return node_times_.size(); }
  const std::vector<double>& nodeTimes() const { return node_times_; }
  /// IMU intervals integrated between node i and i+1 (kept only when recordIntervals(true)).
  void recordIntervals(bool on) { record_ = on; }
  const std::vector<std::vector<ImuPiece>>& intervals() const { return intervals_; }
  /// Ranges left out by the innovation gate, and epochs where the gate was opened after a lock-out.
  size_t rangesGated() const { return gated_; }
  size_t gateReopened() const { return gate_reopened_; }
  /// Ranges attached, as (node index, measurement).
  const std::vector<std::pair<size_t, RangeMeasurement>>& attachedRanges() const { return attached_; }

 private:
  void integratePiece(const ImuPiece& p, backend::Preintegration* pim) const;
  /// The ranges of node k that pass the innovation gate (all of them without a gate).
  std::vector<RangeMeasurement> gate(const std::vector<RangeMeasurement>& ranges, const Pose3& predicted,
                                     const backend::Preintegration& pim, size_t k);
  backend::FactorPtr rangeFactor(size_t node, const RangeMeasurement& r);

  EstimatorParams params_;
  backend::IncrementalSmoother smoother_;
  backend::RobustKernel kernel_;
  std::map<int, Vec3> bs_by_id_;
  bool initialized_ = false;
  std::vector<double> node_times_;
  NavState initial_;
  NavState newest_;
  std::vector<std::pair<size_t, RangeMeasurement>> attached_;
  size_t gated_ = 0, gate_reopened_ = 0, gate_closed_run_ = 0, gate_open_left_ = 0;
  bool record_ = false;
  std::vector<std::vector<ImuPiece>> intervals_;
};

}  // namespace pipeline
}  // namespace til
