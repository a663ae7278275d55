/// @file estimator.h
/// @brief The TOA + IMU estimator: turns an IMU stream and range measurements into the paper's factor graph
///        (nodes at a fixed rate, IMU preintegration and bias random walk between them, range factors to base
///        stations held as variables with tight priors) and runs the incremental smoother. ROS-free: the
///        estimator node, the offline runner, the tests and the benchmarks all drive this class.
///
/// Input contract: one Epoch per node after the first (estimation/stream_estimator.h), as pipeline::InputSequencer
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
#include "toa_imu_localization/common/deployment.h"
#include "toa_imu_localization/common/nav_state.h"
#include "toa_imu_localization/common/param_table.h"
#include "toa_imu_localization/estimation/stream_estimator.h"
#include "toa_imu_localization/common/types.h"

namespace til {
namespace pipeline {

/// The window of the bounded mode where it is on by default (the ROS nodes; scripts/bench_scaling --bounded) [s].
/// 5 s holds 50 nodes at 10 Hz, 250 at the UWB flights' 50 Hz (docs/smoother.md, "Bounded mode").
constexpr double kBoundedWindowS = 5.0;

struct EstimatorParams {
  backend::ImuNoiseParams imu;          ///< noise densities (EuRoC ADIS16448 defaults), gravity
  backend::SmootherParams smoother;     ///< relinearisation and back-substitution thresholds
  /// Bounded mode (docs/smoother.md, "Bounded mode"): the smoother keeps the newest smoother_window_s of nodes
  /// and marginalises older ones into a prior on what stays (its window_groups = the window's nodes). 0: the full
  /// smoother, every node kept and refined to the end. [s]
  double smoother_window_s = 0.0;
  /// Bounded mode: keep the last estimate of every node that left the window, its clock and the verdicts of its
  /// ranges (a compact history for the run's outputs, ~0.3 kB per node). false: they are handed to the
  /// marginalisation callback only (Estimator::onMarginalized) and memory stays bounded over any flight length.
  bool keep_history = true;
  /// Bounded mode: a heading search's hypotheses run the full smoother until the search ends, and the window
  /// comes back over the next updates (SmootherParams::marginalize_max_groups per update). Within a window, the
  /// marginal prior holds a turning hypothesis' older nodes at their heading of then: on the real flights const3
  /// and traj2 the search then ends undecided where the full smoother's decides. Off by default: with it, the
  /// search's steps wait longer for its hypotheses (worst step 11 -> 63 ms on one flight), and two flights' online
  /// ATE rose 3-6.5 % (docs/realtime.md, "The heading search in the bounded mode").
  bool search_full_smoother = false;
  /// Bounded mode with keep_history: also keep the factors of the nodes that left the window, so that the final
  /// refinement (Estimator::refine) solves the whole flight, from each node's estimate as it left, and the
  /// smoothed outputs are the full smoother's MAP estimate. It costs the memory of the factors (kept) and of a full
  /// smoother's factorisation (during the refinement only). false: the final refinement refines the window only,
  /// and a node that left keeps its estimate of then.
  bool refine_history = true;
  double node_rate_hz = 10.0;           ///< graph nodes per second (the paper: 10 Hz, twice the TOA rate)
  double prior_rot_sigma_rad = 0.01;    ///< prior on the first node's attitude [rad]
  double prior_pos_sigma_m = 0.01;      ///< prior on the first node's position [m]
  double prior_vel_sigma_mps = 0.01;    ///< prior on the first node's velocity [m/s]
  double prior_bias_gyro_sigma = 0.1;   ///< prior on the initial gyro bias [rad/s]
  double prior_bias_acc_sigma = 0.1;    ///< prior on the initial accel bias [m/s^2]
  double bs_prior_sigma_m = 0.001;      ///< prior on each base station position [m] (the paper: "small")
  /// true: a station without a position_sigma_m of its own is a constant at its deployed position instead of a
  /// variable with the bs_prior_sigma_m prior. Every range factor touches its stations, so as variables they sit
  /// in every node's separator (3 per station): with 8 stations a frontal matrix of 55 instead of 31 rows. The
  /// estimate differs by what the tight prior lets the stations move. false: the paper's graph.
  bool fixed_stations = false;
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
  std::string range_robust_kernel = "huber";  ///< none | huber | cauchy | max_mixture
  double range_robust_threshold = 3.0;  ///< kernel threshold in sigmas (huber, cauchy)
  /// max_mixture (backend/robust_kernel.h; Olson and Agarwal 2013): NLOS component of weight w, std s sigma and
  /// mean mu [m] on the late side (ranges; TDOA uses mean 0).
  double range_mixture_nlos_weight = 0.05;  ///< w in (0, 1)
  double range_mixture_nlos_scale = 1000.0;  ///< s > 1
  double range_mixture_nlos_mean_m = 0.0;  ///< mu >= 0 [m]
  /// The range factors' kernel from the fields above (throws std::invalid_argument on bad values).
  backend::RobustKernel rangeKernel() const;
  /// Innovation gate: a range whose residual against the IMU prediction of its node exceeds this many standard
  /// deviations of the predicted range (the newest node's marginal covariance, carried over the interval, plus the
  /// range's own sigma) is not used (0: no gate). If every range of gate_reopen_epochs epochs in a row is gated,
  /// the gate stays open for the next gate_reopen_epochs epochs, so that a wrong estimate cannot lock them out.
  double range_gate_sigmas = 6.0;
  int range_gate_reopen_epochs = 10;
  Vec3 lever_arm_body_m = Vec3::Zero(); ///< body-to-antenna offset [m]
  /// Online IMU noise level (docs/util_uwb.md, "What is estimated from the flight"): the accelerometer's white-noise
  /// density (and the gyro's with imu_noise_adapt_gyro) of new IMU factors is scaled by s >= 1, driven by the range innovations so that their median z^2 stays
  /// at that of a consistent estimate (0.455, the median of chi-square with one degree of freedom): s grows
  /// 4x per second while the median over imu_noise_window_s exceeds 1.5 times it, and shrinks 2x per second
  /// while it is below 0.67 times it. Vibration that the static densities do not describe shows as innovations
  /// larger than predicted (an innovation-based adaptive filter: Mehra, "Approaches to adaptive filtering", IEEE
  /// TAC 17(5), 1972). Needs the innovation gate (range_gate_sigmas > 0). Off: s = 1.
  bool imu_noise_adaptation = false;
  /// Whether s also scales the gyroscope's density. Default: the accelerometer's only. Vibration rectifies on the
  /// accelerometer (pilot0425 flights: a body-frame offset of 2-5 m/s^2 that comes and goes with the vibration,
  /// where the motion explains 0.2 m/s^2), while the gyro's in-flight mean stays at the rates the ground truth
  /// gives; scaling the gyro too lets the attitude wander to absorb the accelerometer's errors.
  bool imu_noise_adapt_gyro = false;
  /// Downward ranges to the floor (backend/height_factor.h; Epoch::heights): used when max_height_range_m > 0,
  /// each with sigma height_sigma_m and a Cauchy kernel at height_robust_threshold sigmas (an obstacle under the
  /// vehicle shortens the range by decimetres: it is down-weighted, not fitted). The floor height is one state,
  /// started from the first range and the node's height, with prior std floor_prior_sigma_m.
  double max_height_range_m = 0.0;      ///< [m]; 0: heights are not used
  double height_sigma_m = 0.02;         ///< [m]
  double height_robust_threshold = 3.0; ///< [sigmas]
  double floor_prior_sigma_m = 1.0;     ///< [m]
  double imu_noise_max_scale = 100.0;   ///< upper bound of s
  double imu_noise_window_s = 2.0;      ///< innovations over this window drive s [s]
  /// Range-error states (docs/measurement_models.md): none (the paper's graph), common (one constant offset added
  /// to every TOA / RTT range of every station, e.g. a UWB antenna delay left uncalibrated; it cancels in TDOA),
  /// constant (one bias per BS),
  /// random_walk or gauss_markov (one bias per BS and node, with a process factor per node interval;
  /// backend/range_error_factors.h). The bias adds to every range of its BS (TOA, RTT, pseudorange; a TDOA gets
  /// bias_bs - bias_ref). Prior: N(the deployment's range_bias_m or 0, range_bias_sigma_m^2).
  std::string range_bias_model = "none";
  double range_bias_sigma_m = 0.5;      ///< prior std of each bias; gauss_markov: the steady-state std [m]
  double range_bias_walk = 0.002;       ///< random_walk: std growth [m/sqrt(s)] (docs/measurement_models.md: 0.02 costs 4x on white ranges)
  double range_bias_tau_s = 20.0;       ///< gauss_markov: correlation time [s]
  /// > 0: the mean of the stations' biases (minus the mean of their prior means) is held at 0 with this std, at
  /// every node with biases [m] (MeanFactor); only relative biases are then estimated. 0: no such factor.
  double range_bias_mean_sigma_m = 0.0;
  /// Receiver clock: none (pseudoranges are rejected) or two_state (offset c dt [m] and drift [m/s] per node,
  /// Brown & Hwang's two-state model; backend/range_error_factors.h). PSDs are c^2 times the clock's S_f, S_g;
  /// the defaults are a TCXO's (Brown & Hwang, 4th ed., Table 9.1: h0 = 2e-19, h-2 = 2e-20; S_f = h0 / 2,
  /// S_g = 2 pi^2 h-2), i.e. S_f c^2 = 0.009 m^2/s and S_g c^2 = 0.036 m^2/s^3.
  std::string clock_model = "none";
  double clock_offset_psd = 0.009;      ///< S_f c^2 [m^2/s]
  double clock_drift_psd = 0.036;       ///< S_g c^2 [m^2/s^3]
  double clock_prior_offset_sigma_m = 1e4;   ///< prior on the first node's offset [m] (1e4 m: 33 us)
  double clock_prior_drift_sigma_mps = 1e3;  ///< prior on the first node's drift [m/s] (1e3 m/s: 3.3 ppm)
  std::vector<BaseStation> base_stations;  ///< the deployment's positions (positionsOf(loadStations(file))); required
  /// Per-station position prior std of the deployment file, by BS id (setStations fills it; else bs_prior_sigma_m).
  /// The deployment's calibrated range_bias_m is not here: the input path (pipeline::InputSequencer) subtracts it
  /// from the ranges of every estimator, so the bias states model what is left, with prior mean 0.
  std::map<int, double> bs_position_sigma_m;
  /// base_stations and bs_position_sigma_m from a deployment.
  void setStations(const std::vector<StationConfig>& stations);
  /// Whether station bs_id is a position variable of the graph: always, unless fixed_stations holds it constant
  /// (a station with a position_sigma_m of its own stays a variable).
  bool stationIsVariable(int bs_id) const { return !fixed_stations || bs_position_sigma_m.count(bs_id) != 0; }
  /// Every problem found (empty when valid).
  std::vector<std::string> validate() const;
  /// The node grid and input checks (for the sequencer).
  EpochGridParams grid() const;
  /// The smoother's parameters: smoother, with window_groups from smoother_window_s when that is set.
  backend::SmootherParams smootherParams() const;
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
  /// Normalised innovations of the node's ranges against the IMU prediction (computed with the gate; empty
  /// without it).
  std::vector<RangeInnovation> innovations;
};

/// How the estimator treated one range it was given (docs/measurement_models.md, "NLOS detection"). A range is
/// flagged (as NLOS / outlier) if the innovation gate left it out, or if the robust kernel of its factor treats it
/// as an outlier (backend::Factor::downweighted: a Huber / Cauchy whitened residual beyond range_robust_threshold
/// sigmas, or max-mixture choosing the NLOS component). Without a kernel and a gate nothing is flagged.
struct RangeVerdict {
  size_t node = 0;
  RangeMeasurement meas;
  bool gated = false;           ///< left out by the innovation gate when its node was added (it has no factor)
  bool flagged_online = false;  ///< gated, or down-weighted at the estimate right after the update that added it
  bool flagged_final = false;   ///< gated, or down-weighted at the estimate when rangeVerdicts() is called
};

/// The flags against the ranges' LOS truth, positive = NLOS. Ranges with LosTruth::kUnknown are not counted.
struct NlosDetection {
  size_t ranges_with_truth = 0;  ///< = true_positive + false_positive + false_negative + true_negative
  size_t true_positive = 0;      ///< NLOS, flagged
  size_t false_positive = 0;     ///< LOS, flagged
  size_t false_negative = 0;     ///< NLOS, accepted
  size_t true_negative = 0;      ///< LOS, accepted
  double precision() const;      ///< tp / (tp + fp); NaN when nothing with truth is flagged
  double recall() const;         ///< tp / (tp + fn); NaN when no range is NLOS
};
/// Counts flagged_final (final_estimate) or flagged_online.
NlosDetection nlosDetection(const std::vector<RangeVerdict>& verdicts, bool final_estimate);

class Estimator {
 public:
  explicit Estimator(const EstimatorParams& params);

  /// Start at t0 with the given state as prior mean (the paper: the first ground-truth pose and velocity).
  void initialize(const NavState& x0);
  /// The same with these prior standard deviations instead of the prior_*_sigma fields (the self-initialisation).
  void initialize(const NavState& x0, const InitialSigmas& sigmas);
  bool initialized() const { return initialized_; }
  /// The state given to initialize() (the prior mean of node 0).
  const NavState& initialState() const { return initial_; }

  /// Create the node of epoch e (e.index must be numNodes()): IMU factor over e.imu, its ranges, and the late
  /// ranges of e attached to their (existing) nodes. Returns the update.
  NodeUpdate addEpoch(const Epoch& e);

  /// Exact solution of the current linear system for every node (a full back-substitution, O(nodes)); call
  /// before reading smoothed() when the final MAP estimate matters more than the update time.
  void solveFull() { smoother_.backsubstituteAll(); }
  /// The final refinement, once the last epoch is in: Gauss-Newton over the whole graph (IncrementalSmoother::
  /// refine), or, in the bounded mode with refine_history, over the whole flight's factors in a full smoother
  /// rebuilt from them, whose solution the outputs (smoothed(), the verdicts, the clocks, the biases and stations,
  /// the floor) then read. Returns the iterations run. A later addEpoch() drops that solution.
  int refine(int max_iterations);
  /// Smoothed estimate of every node so far (bounded mode: those that left the window as they left it, unless
  /// keep_history is off, then only the window's; after refine() with refine_history, every node refined).
  std::vector<NavState> smoothed() const;
  /// Bounded mode: called with the last estimate of each node as it leaves the window, oldest first.
  void onMarginalized(std::function<void(const NavState&)> f) { on_marginalized_ = std::move(f); }
  /// Bounded mode: the nodes that have left the window (every node below this index).
  size_t firstLiveNode() const { return first_live_; }
  /// Late ranges and heights for a node that had left the window: not used, counted.
  size_t lateTooOld() const { return late_too_old_; }
  /// The newest node's estimate propagated over the IMU pieces received since (IMU-rate odometry).
  std::optional<NavState> propagated(const std::vector<ImuPiece>& since_newest) const;
  /// Marginal covariance of the newest node's pose, 6x6 in the tangent [dtheta, dp] (empty before init).
  MatX newestPoseCovariance() const;
  /// Joint marginal covariance of the newest node's pose and velocity, 9x9 in [dtheta, dp, dv] (empty before init).
  MatX newestPoseVelocityCovariance() const;

  const backend::IncrementalSmoother& smoother() const { return smoother_; }
  backend::IncrementalSmoother& smoother() { return smoother_; }
  const EstimatorParams& params() const { return params_; }
  /// Runtime reconfiguration: takes the range robust kernel, its threshold and mixture parameters, the innovation gate
  /// (range_gate_sigmas) and the smoother's relinearisation threshold from p; every other field of p is ignored.
  /// The kernel applies to range factors added from now on (factors already in the graph keep theirs). Throws
  /// std::invalid_argument naming every bad field (EstimatorParams::validate() on the result), and then changes
  /// nothing.
  void retune(const EstimatorParams& p);
  /// A heading search's hypothesis (StreamEstimator::setSearching): while true, the smoother's
  /// relinearize_max_reach is lifted, and in the bounded mode its window too (search_full_smoother). Once false,
  /// the window comes back over the next updates (SmootherParams::marginalize_max_groups per update).
  void setSearching(bool searching);
  /// The bounded mode (smoother_window_s > 0), whether or not the window is lifted for a heading search.
  bool bounded() const { return params_.smoother_window_s > 0.0; }
  size_t numNodes() const { return node_base_ + node_times_.size(); }
  /// The time of node i (throws std::out_of_range for a node that left the window without history).
  double nodeTime(size_t i) const { return node_times_.at(i - node_base_); }
  /// IMU intervals integrated between node i and i+1 (kept only when recordIntervals(true)).
  void recordIntervals(bool on) { record_ = on; }
  const std::vector<std::vector<ImuPiece>>& intervals() const { return intervals_; }
  /// Downward ranges turned into height factors, and the floor height's estimate (NaN before the first).
  size_t heightsUsed() const { return heights_used_; }
  double floorEstimate() const;
  /// The IMU noise scale s in force (imu_noise_adaptation), its largest and mean value so far.
  double imuNoiseScale() const { return imu_scale_; }
  double imuNoiseScaleMax() const { return imu_scale_max_; }
  double imuNoiseScaleMean() const { return imu_scale_n_ ? imu_scale_sum_ / double(imu_scale_n_) : 1.0; }
  /// Ranges left out by the innovation gate, and epochs where the gate was opened after a lock-out.
  size_t rangesGated() const { return gated_; }
  size_t gateReopened() const { return gate_reopened_; }
  /// Ranges attached, as (node index, measurement): all of them, or in bounded mode those of the window's nodes.
  std::vector<std::pair<size_t, RangeMeasurement>> attachedRanges() const;
  /// How many ranges were attached in all.
  size_t rangesAttached() const { return ranges_attached_; }
  /// Every range given to addEpoch: the attached ones (in attachedRanges() order), then those the gate left out;
  /// flagged_final at the current estimate (after the run's final refinement, the final one).
  std::vector<RangeVerdict> rangeVerdicts() const;
  /// Whether range-bias / clock states are in the graph.
  bool hasRangeBias() const { return bias_model_ != BiasModel::kNone; }
  bool hasClock() const { return clock_on_; }
  /// Current estimate of each BS's range bias at the newest node [m] (empty without bias states).
  std::map<int, double> rangeBiasEstimates() const;
  /// Current estimate of each BS position [m] (a fixed station's: its deployed position).
  std::map<int, Vec3> bsPositionEstimates() const;
  /// Whether station bs_id is a position variable of the graph (else a constant: fixed_stations).
  bool stationIsVariable(int bs_id) const { return params_.stationIsVariable(bs_id); }
  /// Receiver clock [offset m, drift m/s] at every node (empty without a clock model).
  std::vector<Eigen::Vector2d> clockEstimates() const;

 private:
  void integratePiece(const ImuPiece& p, backend::Preintegration* pim) const;
  /// The ranges of node k that pass the innovation gate (all of them without a gate); the others go to *left_out.
  std::vector<RangeMeasurement> gate(const std::vector<RangeMeasurement>& ranges, const Pose3& predicted,
                                     const backend::Preintegration& pim, size_t k,
                                     std::vector<RangeMeasurement>* left_out);
  backend::FactorPtr rangeFactor(size_t node, const RangeMeasurement& r);
  enum class BiasModel { kNone, kCommon, kConstant, kRandomWalk, kGaussMarkov };
  backend::Key biasKey(size_t node, int bs_id) const;
  /// Predicted measurement of r at antenna position p_ant with the newest bias / clock estimates, and its gradient
  /// with respect to p_ant.
  double predictMeasurement(const RangeMeasurement& r, const Vec3& p_ant, Vec3* grad) const;
  /// The newest estimate of a station with position_sigma_m, the deployed position of any other.
  const Vec3& stationPosition(int bs_id) const;
  void addRangeErrorStates(size_t k, double dt, const std::vector<RangeMeasurement>& ranges, const Pose3& Tk,
                           backend::Values* vals, backend::FactorList* fs);
  void readRangeErrorStates(size_t k);
  void addBiasMeanFactor(size_t k, backend::FactorList* fs) const;
  /// Bounded mode, after an update: what the smoother marginalised into the archive (or the callback).
  void archiveMarginalized();

  EstimatorParams params_;
  backend::IncrementalSmoother smoother_;
  bool searching_ = false;  // setSearching()
  /// sp with what a heading search's hypothesis lifts while searching_.
  backend::SmootherParams searchingParams(backend::SmootherParams sp) const;
  backend::RobustKernel kernel_;
  backend::RobustKernel height_kernel_;  // Cauchy at height_robust_threshold
  std::map<int, Vec3> bs_by_id_;
  std::map<int, Vec3> bs_calibrated_;       // newest estimate of each station with position_sigma_m (the gate's)
  BiasModel bias_model_ = BiasModel::kNone;
  std::map<int, double> bias_newest_;       // newest estimate per BS (the gate's prediction)
  bool clock_on_ = false, clock_informed_ = false;
  Eigen::Vector2d clock_newest_ = Eigen::Vector2d::Zero();
  double clock_pred_ = 0.0;  // the new node's predicted clock offset (the gate's prediction)
  bool initialized_ = false;
  std::deque<double> node_times_;  // from node node_base_ on (bounded mode without history: the window's)
  size_t node_base_ = 0;
  NavState initial_;
  NavState newest_;
  struct Attached {
    size_t node = 0;          // the range's node
    size_t live_from = 0;     // the first live node when it was added (its node is not older)
    RangeMeasurement meas;
    backend::FactorPtr factor;
    bool flagged_online = false;  // set after the update that adds it (addEpoch)
  };
  std::deque<Attached> attached_;  // in bounded mode those of the window's nodes
  /// Its verdict, flagged_final at the estimate at.
  static RangeVerdict verdictOf(const Attached& a, const backend::Values& at);
  size_t ranges_attached_ = 0;
  std::vector<std::pair<size_t, RangeMeasurement>> gated_ranges_;  // left out by the gate, as (node, measurement)
  // Bounded mode: nodes below first_live_ have left the smoother.
  size_t first_live_ = 0, late_too_old_ = 0;
  std::vector<NavState> archive_;               // their last estimates (keep_history)
  std::vector<Eigen::Vector2d> clock_archive_;  // their clocks (keep_history, clock model)
  std::vector<RangeVerdict> verdict_archive_;   // the verdicts of their ranges (keep_history)
  // Bounded mode with refine_history: every update given to the smoother, the last estimate of every variable
  // that left it, the factors of verdict_archive_'s ranges, and refine()'s solution of the whole flight.
  bool historyFactorsKept() const;
  struct HistoryUpdate {
    backend::FactorList factors;
    std::vector<backend::Key> keys, roots;  // the variables it added, and those of them in the root group
  };
  std::vector<HistoryUpdate> history_;
  void keepHistory(const backend::FactorList& fs, const backend::Values& vals, const std::vector<backend::Key>& roots);
  backend::Values history_values_;
  backend::FactorList verdict_factors_;
  std::optional<backend::Values> refined_history_;
  /// The final estimate of a variable: refine()'s solution of the whole flight if there is one, else the smoother's.
  backend::Variable finalEstimate(backend::Key k) const;
  std::function<void(const NavState&)> on_marginalized_;
  std::vector<RangeInnovation> innovations_;  // of the last gate() call
  void addHeights(const std::vector<std::pair<size_t, HeightMeasurement>>& hs, const Pose3& Tk,
                  backend::Values* vals, backend::FactorList* fs, std::vector<backend::Key>* roots);
  bool floor_init_ = false;
  size_t heights_used_ = 0;
  void adaptImuNoise(double t_s, double dt_s);
  double imu_scale_ = 1.0, imu_scale_max_ = 1.0, imu_scale_sum_ = 0.0;
  size_t imu_scale_n_ = 0;
  std::deque<std::pair<double, double>> z2_window_;  // (t, z^2) of recent innovations
  size_t gated_ = 0, gate_reopened_ = 0, gate_closed_run_ = 0, gate_open_left_ = 0;
  bool record_ = false;
  std::vector<std::vector<ImuPiece>> intervals_;
};

}  // namespace pipeline
}  // namespace til
