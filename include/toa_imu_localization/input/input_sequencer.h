/// @file input_sequencer.h
/// @brief The one input path of every estimator (graph, PF, ESKF, multilateration), ROS-free: the offline runner
///        and the ROS nodes feed it raw IMU samples, TOA range arrays and ground-truth poses in arrival order and
///        do nothing else. It applies the input checks (common/input_checks.h), holds each IMU sample until the TOA
///        epoch at or before it has arrived (at most toa_wait_s of IMU time), buffers everything before
///        initialisation, initialises (ground truth, configured state or static IMU levelling), cuts the IMU stream
///        at the estimator's epoch grid, queues pending and late ranges, resets on a time jump, and hands the
///        estimator one Epoch at a time. An exception from the estimator is counted and the run goes on with a
///        fresh estimator started from the last good state (at most max_recoveries times).
#pragma once

#include <deque>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "toa_imu_localization/common/param_table.h"
#include "toa_imu_localization/common/reject_counter.h"
#include "toa_imu_localization/estimation/stream_estimator.h"
#include "toa_imu_localization/input/epoch_sequencer.h"
#include "toa_imu_localization/input/ground_truth_buffer.h"
#include "toa_imu_localization/estimation/heading_search.h"
#include "toa_imu_localization/estimation/integrity.h"
#include "toa_imu_localization/input/run_record.h"

namespace til {
namespace pipeline {

/// How the initial state is found (ROS keys init_mode, initial_*, static_window_s).
struct InitParams {
  /// ground_truth | config | static_imu | auto. auto (no ground truth, no user input): the first window of
  /// static_window_s in which the vehicle is still (mean specific force within 0.4 m/s^2 of gravity, i.e. under
  /// 0.2 m/s of velocity change over 0.5 s, and mean rate under 0.1 rad/s; vibration is allowed) gives roll, pitch
  /// and the gyro bias (static_alignment.h); the ranges of that window give the position (estimation/range_fix.h);
  /// the heading is searched from the data (heading_search.h, heading_hypotheses yaws).
  std::string mode = "ground_truth";
  Vec3 position_m = Vec3::Zero();     ///< config / static_imu
  Vec3 rpy_rad = Vec3::Zero();        ///< config: roll pitch yaw (ZYX); static_imu uses only the yaw
  Vec3 velocity_mps = Vec3::Zero();   ///< config / static_imu
  Vec3 gyro_bias_radps = Vec3::Zero();
  Vec3 acc_bias_mps2 = Vec3::Zero();
  double static_window_s = 1.0;       ///< static_imu, auto: length of the rest window [s]
  int heading_hypotheses = 8;         ///< auto: initial yaws searched (1: the heading initial_rpy_rad.z)
  /// auto: a hypothesis that trails the best by the search's decision margin and ratio leaves the search then
  /// (HeadingSearchParams::prune), instead of at the decision
  bool heading_prune = true;
  /// auto: hypotheses stepped at once on threads of their own (0: one per CPU, 1: in turn); the results do not
  /// depend on it
  int heading_threads = 0;
  /// auto: the output comes from the best hypothesis as of this many epochs before; the others step behind it
  /// on the other threads (HeadingSearchParams::lag_epochs; 0: every hypothesis at every epoch)
  int heading_lag_epochs = 25;
  /// The heading search's parameters from these (one mapping, for the search and the validation).
  HeadingSearchParams headingSearch() const;
  /// auto: prior std of the self-initialised position beyond the range fix's own [m], and of roll / pitch [rad].
  double auto_position_sigma_m = 0.1;
  double auto_tilt_sigma_rad = 0.05;
  /// auto: prior std of the gyro bias the still window measured [rad/s]. The mean rate over 0.5 s at rest is
  /// known to about 1e-3 rad/s; this allows for the bias shift of a MEMS gyro once the motors run (vibration and
  /// warm-up). A loose prior (the estimator's 0.1 rad/s) lets the graph turn the heading at up to 0.6 rad/s against
  /// a gyro that reads zero, to explain accelerometer errors by a rotation (pilot0425 flights, docs/util_uwb.md).
  double auto_gyro_bias_sigma_radps = 0.005;
};

struct SequencerParams {
  InitParams init;
  double toa_rate_hz = 5.0;           ///< expected TOA rate (the IMU hold waits for epochs on this grid)
  double toa_wait_s = 0.3;            ///< hold each IMU sample at most this long (IMU time) for its TOA [s]
  /// While the TOA stream is live (setToaStreamLive: its epochs are still arriving, only behind the IMU, as in a
  /// playback faster than the TOA source computes), hold each IMU sample at most this long (IMU time) instead: its
  /// epoch is on the way. Bounds the hold's memory (at 1 kHz IMU, 300 s is 300000 samples, about 17 MB) [s].
  double toa_wait_live_s = 300.0;
  /// Also hold each IMU sample until the ranges stamped up to this long after it have arrived (0: only those at or
  /// before it, the grid's epochs). Asynchronous ranges (UWB) attach to a node up to range_time_tolerance_s after
  /// it: with this at least that tolerance, they reach the estimator before the node instead of late [s].
  double toa_hold_extra_s = 0.0;
  double reset_on_time_jump_s = 1.0;  ///< a stamp this far back restarts the run (bag --loop) [s]
  double max_imu_bridge_s = 10.0;     ///< an IMU gap longer than this restarts the run instead of being bridged [s]
  int max_recoveries = 10;            ///< estimator failures survived (restart from the last good state)
  int fail_at_epoch = -1;             ///< test only: throw once when epoch fail_at_epoch is processed (-1: never)
  /// Calibrated range bias per station id (rangeBiasesOf(stations) of the deployment's range_bias_m): every kToa
  /// range that reaches addRanges() gets it removed (removeRangeBias), before any check, for every estimator.
  std::map<int, double> range_bias_m;
  /// Integrity from the estimator's innovations (integrity.h); with init_mode auto, lost re-initialises from the
  /// ranges (reinit_on_lost), keeping the run so far.
  IntegrityParams integrity;
  bool reinit_on_lost = true;
  double reinit_window_s = 0.5;       ///< ranges over this long after a loss give the new position [s]
  /// ROS keys: init_mode, initial_position_m, initial_rpy_rad, initial_velocity_mps, initial_gyro_bias_radps,
  /// initial_acc_bias_mps2, static_window_s, toa_rate_hz, toa_wait_s, reset_on_time_jump_s, max_recoveries,
  /// test_fail_at_epoch, max_imu_bridge_s, toa_hold_extra_s, toa_wait_live_s, heading_hypotheses, heading_prune,
  /// heading_threads, heading_lag_epochs, auto_position_sigma_m,
  /// auto_tilt_sigma_rad, auto_gyro_bias_sigma_radps, reinit_on_lost, reinit_window_s, integrity_*.
  ParamTable table();
  /// Every problem found (empty when valid); have_ground_truth: a ground-truth stream is fed.
  std::vector<std::string> validate(bool have_ground_truth = true) const;
};

/// What the sequencer reports back (every member optional).
struct SequencerEvents {
  std::function<void(const NavState& x0)> initialized;
  std::function<void(const StreamUpdate& u, const Epoch& e)> update;  ///< after each estimator update
  std::function<void(const ImuSample& s)> imu;  ///< each IMU sample after the estimator has it (odometry)
  std::function<void(const std::string& why)> reset;  ///< a time jump restarted the run
  std::function<void(const std::string& w)> warn;     ///< rate-limited warnings
};

class InputSequencer {
 public:
  using Factory = std::function<std::shared_ptr<StreamEstimator>()>;
  /// make builds a fresh estimator (first use, time-jump reset, recovery). Throws std::invalid_argument on bad
  /// parameters.
  InputSequencer(const SequencerParams& p, Factory make, SequencerEvents events = {});
  /// Start from an existing, not initialised estimator; without make (empty) a failure cannot be recovered.
  InputSequencer(const SequencerParams& p, std::shared_ptr<StreamEstimator> first, Factory make,
                 SequencerEvents events = {});

  void addImu(const ImuSample& s);
  /// One TOA epoch (a ToaRangeArray): its stamp and ranges. An epoch stamped no time of a flight (NaN, Inf, beyond
  /// kMaxStampS) is dropped, and so is a range stamped so before the start (counted in rejected() as
  /// node_toa_rejected).
  void addRanges(double stamp_s, const std::vector<RangeMeasurement>& ranges);
  /// A downward range to the floor (after initialisation; earlier ones are not used).
  void addHeight(const HeightMeasurement& h);
  /// A ground-truth body pose (initial state in ground_truth mode).
  void addGroundTruth(const StampedPose& p);
  /// Whether the TOA stream is live now: its epochs still arrive (the caller knows it from the wall clock; the
  /// sequencer has none). While it is, a held IMU sample waits for its epoch up to toa_wait_live_s instead of
  /// toa_wait_s; when it no longer is, what waited toa_wait_s goes on at once. Off unless set (the offline runner
  /// gives every input in order: nothing is ever late there).
  void setToaStreamLive(bool live);
  /// Whether the input arrives faster than real time (a fast playback; the caller knows it from the wall clock).
  /// Before the start the IMU is then kept for toa_wait_live_s instead of the last 10 s: a TOA source that
  /// computes its epochs from the same playback sends its first one after the IMU has run ahead by seconds of IMU
  /// time (at 1000x, 10 ms of wall time are 10 s of IMU), and the start at that epoch finds the IMU since it
  /// still there. Off unless set (the offline runner).
  void setFastPlayback(bool fast);
  /// Ranges dropped with a start that was refused because the IMU since it was no longer kept (its TOA came that
  /// far behind the IMU): input lost, over the whole run (node_toa_start_lost counts the refusals).
  size_t rangesLostAtStart() const { return ranges_lost_at_start_; }
  /// End of input: hands over every held sample and lets the estimator finish (the graph's final refinement).
  void finish();
  /// Operation: start over with a fresh estimator initialised at pose (the velocity and bias of the newest
  /// estimate, zero if there is none), at the first TOA epoch from now on (the node grid starts on a TOA stamp).
  /// The run so far is kept (trajectory() and online() go on). Throws std::invalid_argument on a non-finite pose
  /// (nothing changed then).
  void setPose(const Pose3& pose, const std::string& why);
  /// Operation: start over as at the beginning (init_mode), keeping the run so far.
  void restart(const std::string& why);
  /// The newest estimate (the last good state), if any.
  std::optional<NavState> newest() const { return last_good_; }

  bool initialized() const { return est_->initialized(); }
  /// True once the estimator failed more than max_recoveries times: input is ignored from then on.
  bool failed() const { return failed_; }
  StreamEstimator& estimator() { return *est_; }
  const StreamEstimator& estimator() const { return *est_; }
  /// Final trajectory: those of estimators replaced after a failure, then the current one's.
  std::vector<NavState> trajectory() const;
  /// Input rejections and estimator faults by reason (every estimator of this run).
  std::map<std::string, size_t> rejected() const;
  size_t rejectedTotal() const;
  const std::vector<ImuPiece>& openInterval() const { return grid_->openInterval(); }
  /// The newest estimate carried forward to the last IMU sample handed over.
  std::optional<NavState> propagated() const;
  const Trajectory& groundTruth() const { return gt_all_; }
  /// The state right after each update, and the update times (since the last reset).
  const Trajectory& online() const { return online_; }
  const std::vector<double>& updateMs() const { return update_ms_; }
  /// Per update, the wall time of the estimator's step (RunRecord::step_ms).
  const std::vector<double>& stepMs() const { return step_ms_; }
  /// What a run leaves behind (run_record.h): the final and online trajectories, the ground truth received, the
  /// update times, rejections, and under "run" errors, failed, resets, ranges_late and the estimator's diagnostics
  /// as <name>_<key>.
  RunRecord record() const;
  size_t errors() const { return errors_; }
  /// Estimator updates since the last reset (counted with or without the history of online() and updateMs()).
  size_t updates() const { return updates_; }
  size_t resets() const { return resets_; }
  /// IMU samples held: waiting for their TOA epoch, or before the start (the last 10 s).
  size_t imuHeld() const { return hold_.size(); }
  /// Ranges that reached the estimator after their epoch (see EpochSequencer::lateRanges).
  size_t lateRanges() const { return late_before_ + grid_->lateRanges(); }
  const std::string& lastError() const { return last_error_; }
  /// Integrity after each update (empty when the estimator gives no innovations), and re-initialisations.
  const std::vector<IntegrityRow>& integrity() const { return integrity_rows_; }
  IntegrityState integrityState() const { return monitor_.state(); }
  const std::string& integrityReason() const { return monitor_.reason(); }
  size_t reinitialisations() const { return reinits_; }
  const std::vector<int>& suspectStations() const { return suspects_ever_; }
  /// Stations left out of the estimator at some time of the run (IntegrityParams::exclude_stations), each once.
  const std::vector<int>& excludedStations() const { return excluded_ever_; }

 private:
  /// Start over with a fresh estimator. keep: the run so far stays part of this run's trajectory and online
  /// record (a restart after a gap too long to bridge); otherwise it is dropped (the bag started again).
  void reset(const std::string& why, bool keep = false);
  void tryInitialize();
  std::optional<NavState> initialState();
  std::optional<NavState> autoInitialState();
  /// The self-initialisation's state from the window of length w ending at IMU stamp t_end, or nothing.
  std::optional<NavState> autoInitialStateAt(double t_end, double w);
  /// Integrity after an update; true when it is lost and the run should re-initialise.
  bool checkIntegrity(const StreamUpdate& u);
  void reinitialise();
  void rememberSuspects(const std::vector<int>& ids);  // into suspects_ever_, each once
  /// Fault exclusion (integrity.h StationExclusion): leave out the one station suspected now while the others
  /// agree with the estimate; take back those whose measurements agree with the estimate again. A station left
  /// out in flight no longer degrades the integrity (IntegrityMonitor::forget); one left out at the start stays
  /// flagged for its station window.
  void excludeStations(double t_s);
  void exclude(int id, double t_s, const std::string& why);
  /// A measurement of an excluded station, compared with the newest estimate instead of being fused.
  void compareExcluded(const RangeMeasurement& r);
  void release(bool flush);
  void deliver(const Epoch& e);
  /// The current estimator's trajectory into archived_ (without a restart point, without NaN states).
  void archiveCurrent();
  void recover(const Epoch& e, const std::string& what);
  void warn(const std::string& reason, const std::string& what);
  /// A rate-limited warning that is not an input rejection (self-initialisation, integrity): not in rejected().
  void note(const std::string& reason, const std::string& what);
  std::shared_ptr<StreamEstimator> fresh();

  SequencerParams p_;
  Factory make_;
  SequencerEvents ev_;
  std::shared_ptr<StreamEstimator> est_;
  std::unique_ptr<EpochSequencer> grid_;
  GroundTruthBuffer gt_;
  Trajectory gt_all_;
  std::deque<ImuSample> hold_;
  std::vector<ImuSample> static_window_;
  std::deque<RangeMeasurement> toa_before_init_;
  /// "None yet" of the stamps below: below any stamp (a negative or huge one included).
  static constexpr double kNone = -std::numeric_limits<double>::infinity();
  double first_toa_t_ = kNone, last_toa_t_ = kNone, last_imu_t_ = kNone;
  double pre_start_toa_t_ = kNone;  // the newest TOA epoch's stamp before the start (init_mode auto's windows)
  double trimmed_t_ = kNone;        // the newest IMU stamp dropped from the hold before the start
  size_t ranges_lost_at_start_ = 0;  // ranges of starts refused because the IMU since them was dropped
  std::optional<NavState> last_good_;
  Trajectory online_;
  std::vector<double> update_ms_, step_ms_;
  std::vector<NavState> archived_;
  RejectCounter archived_faults_, own_, notes_;
  size_t errors_ = 0, resets_ = 0, late_before_ = 0, updates_ = 0;
  bool failed_ = false, injected_ = false, toa_live_ = false, fast_playback_ = false;
  bool restarted_ = false;  // the current estimator started at a recovery's restart point (its first state)
  std::string last_error_;
  std::optional<ImuSample> last_released_;
  std::optional<NavState> forced_init_;  // setPose: the next initialisation's state (its stamp: the TOA epoch)
  // init_mode auto
  std::optional<InitialSigmas> init_sigmas_;  // of the state initialState() returned
  std::optional<NavState> reinit_from_;       // lost: the last good state (attitude, biases) to restart from
  double reinit_since_t_ = -1e300, next_auto_try_t_ = -1e300;
  IntegrityMonitor monitor_;
  std::vector<int> init_flagged_;  // stations the self-initialisation's fix found inconsistent
  std::string init_flagged_why_;
  bool integrity_active_ = false;
  std::vector<IntegrityRow> integrity_rows_;
  std::vector<int> suspects_ever_;
  StationExclusion excluded_;
  std::vector<int> excluded_ever_;
  std::map<int, Vec3> station_p_;  // the stations' positions by id (the estimator's grid; fixed for the run)
  size_t reinits_ = 0;
};

}  // namespace pipeline
}  // namespace til
