/// @file offline_run.h
/// @brief The offline pipeline: a recorded (or synthetic) flight -> ranges -> estimator -> trajectories and
///        metrics. Shared by scripts/offline_run, the experiment tools and the tests.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "toa_imu_localization/io/dataset_io.h"
#include "toa_imu_localization/common/deployment.h"
#include "toa_imu_localization/estimation/estimator.h"
#include "toa_imu_localization/sim/faults.h"
#include "toa_imu_localization/input/ground_truth_buffer.h"
#include "toa_imu_localization/estimation/stream_estimators.h"
#include "toa_imu_localization/input/input_sequencer.h"

namespace til {
namespace pipeline {

/// Produces range measurements at the given epochs from the ground truth (positions interpolated at the epoch)
/// to the given stations (the deployment's, with their PRS identities). The trajectory is the ground truth;
/// velocities are by differencing it, as the reference paper does.
using RangeSource = std::function<std::vector<RangeMeasurement>(const Trajectory& groundtruth,
                                                               const std::vector<double>& epochs_s,
                                                               const std::vector<StationConfig>& stations)>;

/// True distance + N(0, sigma^2), one seeded stream per base station (std::mt19937_64 seeded with
/// seed * 1000003 + bs_id), so that adding a station leaves the others' noise unchanged.
RangeSource gaussianRangeSource(double sigma_m, std::uint64_t seed);

/// 5G NR TOA ranges from the radio layer (radio/toa_generator.h): PRS, multipath channel of the scenario, noise,
/// correlation and first-peak detection, for the stations it is given (positions, PRS ids, comb offsets); each
/// measurement carries the detector's sigma.
RangeSource toaRangeSource(const std::string& scenario_dir, const std::string& scenario, const std::string& mode,
                           std::uint64_t seed);

/// Ground-truth position at t by linear interpolation; false if t is outside the trajectory or the bracketing
/// samples are more than max_gap_s apart.
bool interpolatePosition(const Trajectory& gt, double t, Vec3* p, double max_gap_s = 0.05);

struct OfflineOptions {
  std::vector<StationConfig> stations;  ///< the base stations, e.g. loadStations(bs_file, num_bs); required
  double range_rate_hz = 5.0;     ///< TOA epochs per second (the paper: 5 Hz)
  double duration_s = 0.0;        ///< stop after this much flight (0: the whole recording)
  bool batch_check = false;       ///< also run batch LM on the final graph and compare
  bool record_problem = false;    ///< keep the IMU intervals for a problem dump
  int refine_iterations = 10;     ///< final Gauss-Newton refinement of the whole graph (0: none)
  EstimatorParams estimator;      ///< base_stations is overwritten from stations
  FaultSpec faults;               ///< injected before the run: applyToDataset on the data, applyToRanges on the ranges
  double max_gt_gap_s = kMaxGtGapS;  ///< no ranges for an epoch whose bracketing ground-truth poses are further apart
  /// Recorded ranges (a real flight, e.g. loadUtilUwb's twr): fed as they are, at their own stamps, instead of
  /// ranges made by the RangeSource (which is then not called); those outside the cut flight's ground truth are
  /// dropped. Faults apply to them as to generated ones.
  std::optional<std::vector<RangeMeasurement>> recorded_ranges;
  /// The ground truth goes through the EuRoC Vicon marker round trip of the bag (asPlayedFromBag); false for data
  /// whose ground truth is the body pose with no marker extrinsic (UTIL UWB).
  bool euroc_marker_roundtrip = true;
  /// The input sequencer's settings (range_bias_m is replaced by rangeBiasesOf(stations)).
  SequencerParams sequencer;
};

/// The sequencer settings a run with opt uses: opt.sequencer with the stations' calibrated range biases.
SequencerParams sequencerParamsFor(const OfflineOptions& opt);

/// The data from t_s on (IMU samples and ground-truth poses stamped before t_s dropped; int64 stamps kept in step).
Dataset startAt(const Dataset& data, double t_s);

/// A flight ready to feed: the data with the faults applied, cut, as played from its bag, and its ranges.
struct PreparedFlight {
  Dataset flight;
  std::vector<RangeMeasurement> ranges;
  FaultCounts faults;
  size_t epochs_skipped_gt_gap = 0;  ///< TOA epochs without ranges: a ground-truth gap > max_gt_gap_s around them
};
/// t0 of the faults is the first ground-truth pose of data (before any fault).
PreparedFlight prepareFlight(const Dataset& data, const OfflineOptions& opt, const RangeSource& source);

struct OfflineResult {
  Trajectory smoothed, online;    ///< smoothed: every node after the last update; online: newest node per update
  /// Estimator failures during the run (InputSequencer: each restarts the graph from the last good state, at most
  /// max_recoveries times, as the ROS node does); failed: it gave up (the outputs end at the failure). A run with
  /// errors is no success (offline_run exits 1), but what it computed is kept.
  size_t errors = 0;
  bool failed = false;
  std::string last_error;
  /// IMU-rate odometry (estimation/imu_odometry.h): every IMU sample after the initialisation, propagated from the
  /// newest node available when it arrived (as the ROS node publishes /odometry).
  Trajectory odometry;
  std::vector<NavState> smoothed_states;
  std::vector<double> update_ms;  ///< per node update (graph construction + update + newest estimate read)
  std::vector<double> step_ms;    ///< per update, the estimator's whole step (RunRecord::step_ms)
  std::vector<std::string> update_status;
  std::vector<size_t> update_groups;  ///< groups re-eliminated per update
  std::vector<size_t> update_relinearized;  ///< variables relinearised per update
  std::vector<size_t> update_backsubstituted;  ///< groups whose solution was recomputed per update
  std::vector<RangeMeasurement> ranges;  ///< every range generated (also those the estimator rejected)
  FaultCounts faults;             ///< what opt.faults removed or changed
  size_t epochs_skipped_gt_gap = 0;
  std::map<std::string, size_t> rejected;
  size_t damped_updates = 0, failed_updates = 0;
  size_t num_nodes = 0, num_range_factors = 0;
  /// Final estimates of the range biases at the last node (empty without range_bias_model) and of the base
  /// station positions, by BS id (metrics.json: range_bias_estimates_m, bs_position_estimates).
  std::map<int, double> range_bias_estimates_m;
  std::map<int, Vec3> bs_position_estimates_m;
  /// NLOS detection against the ranges' LOS truth (Estimator::rangeVerdicts; metrics.json nlos_detection): at the
  /// final estimate and online (at the update that added each range). The final estimator's ranges only: a
  /// restart begins a new estimator.
  NlosDetection nlos_final, nlos_online;
  NavState initial;
  /// Integrity after each update (estimation/integrity.h), re-initialisations after a loss, stations named.
  std::vector<IntegrityRow> integrity;
  size_t reinitialisations = 0;
  std::vector<int> suspect_stations;
  std::vector<int> excluded_stations;  // left out of the estimator at some time (fault exclusion)
  std::map<std::string, double> diagnostics;  ///< the estimator's (heading search: heading_*)
  int refine_iterations = 0;
  double refine_ms = 0.0;
  // Batch comparison (batch_check).
  bool batch_ran = false;
  double batch_pos_rms_diff_m = 0.0, batch_rot_rms_diff_deg = 0.0;
  Trajectory batch;
  std::string batch_status;
};

/// The flight up to duration_s after the first ground-truth pose (0: all), as scripts/euroc_to_bag --duration cuts
/// it. Throws std::invalid_argument if there is no usable ground truth or IMU stream.
Dataset cutFlight(const Dataset& data, double duration_s, bool need_groundtruth = true);
/// The start of a flight: its first ground-truth pose, else (no ground truth) its first IMU sample.
double startOf(const Dataset& data);
/// The flight with its ground truth as the nodes receive it from the flight's bag (viaViconMarker).
Dataset asPlayedFromBag(const Dataset& data);
/// The ranges the generator node would publish for this flight: epochs first ground-truth stamp + k / rate, each
/// before the last ground-truth pose; none for an epoch whose bracketing ground-truth poses are more than
/// opt.max_gt_gap_s apart (as the node skips it), counted in *skipped_gt_gap.
std::vector<RangeMeasurement> rangesFor(const Dataset& flight, const OfflineOptions& opt, const RangeSource& source,
                                        const std::vector<StationConfig>& stations, size_t* skipped_gt_gap = nullptr);
/// Feed a flight to seq in the order its bag plays through the nodes: IMU and ground truth by stamp (IMU first on
/// a tie, as scripts/euroc_to_bag writes them), each TOA epoch's ranges right after the first ground-truth pose
/// past the epoch (when the generator node can publish it); then seq.finish(). The ROS nodes see the same stream.
/// before_imu (optional) sees each IMU sample just before the sequencer does (the IMU-rate odometry).
void feedAsBag(const Dataset& flight, const std::vector<RangeMeasurement>& ranges, InputSequencer& seq,
               const std::function<void(const ImuSample&)>& before_imu = {});

/// Run the whole pipeline on a dataset. Warnings (rate-limited) go to warn.
OfflineResult runOffline(const Dataset& data, const OfflineOptions& opt, const RangeSource& source,
                         const std::function<void(const std::string&)>& warn = {},
                         const std::function<void(const Estimator&)>& after = {});


/// The estimator a run with opt builds: its stations, graph parameters and refinement.
EstimatorSpec estimatorSpecOf(const OfflineOptions& opt);
/// makeStreamEstimator for the run opt describes.
inline std::unique_ptr<StreamEstimator> makeStreamEstimator(const std::string& name, const OfflineOptions& opt,
                                                            const std::map<std::string, std::string>& settings = {},
                                                            std::uint64_t seed = 1) {
  return makeStreamEstimator(name, estimatorSpecOf(opt), settings, seed);
}

struct StreamRunResult {
  size_t errors = 0;                 ///< estimator failures (InputSequencer: counted, restarted)
  bool failed = false;               ///< the estimator could not go on
  Trajectory trajectory;             ///< final trajectory (smoothed for the graph, the filter's estimates otherwise)
  Trajectory online;                 ///< state right after each update
  std::vector<double> update_ms;     ///< per update
  std::vector<double> step_ms;       ///< per update, the estimator's whole step
  std::vector<std::string> update_status;
  std::vector<RangeMeasurement> ranges;  ///< every range generated
  FaultCounts faults;                ///< what opt.faults removed or changed
  size_t epochs_skipped_gt_gap = 0;
  std::map<std::string, size_t> rejected;
  std::map<std::string, double> diagnostics;
  bool has_orientation = true;
  NavState initial;
  double finish_ms = 0.0;            ///< time of finish() (the graph's final refinement)
};

/// Feed est (not initialised yet) with the dataset's IMU, ground truth and the source's ranges through the
/// InputSequencer, in the order a bag of the dataset plays them (feedAsBag), exactly as runOffline feeds the graph.
/// on_update, if given, is called after each estimator update (with the estimator, e.g. to read its covariance).
StreamRunResult runOfflineWith(const Dataset& data, const OfflineOptions& opt, const RangeSource& source,
                               StreamEstimator& est,
                               const std::function<void(const StreamUpdate&, const Epoch&)>& on_update = {});

}  // namespace pipeline
}  // namespace til
