// offline_run: run the TOA + IMU estimator on a recorded or synthetic flight and write trajectories, timings
// and metrics. See --help.
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <numeric>
#include <optional>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "toa_imu_localization/io/dataset_io.h"
#include "toa_imu_localization/io/json_io.h"
#include "toa_imu_localization/sim/synthetic.h"
#include "toa_imu_localization/eval/metrics.h"
#include "toa_imu_localization/eval/report.h"
#include "toa_imu_localization/eval/statistics.h"
#include "toa_imu_localization/estimation/problem_writer.h"
#include "toa_imu_localization/experiment/offline_run.h"
#include "toa_imu_localization/estimation/stream_estimators.h"
#include <sys/resource.h>

using namespace til;
namespace fs = std::filesystem;

namespace {

const char* kUsage = R"(Usage: scripts/offline_run [options] --out DIR

Runs the factor-graph estimator (IMU preintegration + TOA ranges, incremental smoother), or one of the baselines
(--estimator), on a flight and writes
  DIR/metrics.json      ATE (unaligned) and per-axis RMSE of the smoothed and online trajectories, timings,
                        rejected inputs
  DIR/smoothed_tum.txt  final estimate of every node (TUM: t x y z qx qy qz qw)
  DIR/online_tum.txt    newest node right after each update
  DIR/odometry_tum.txt  IMU-rate odometry: each IMU sample propagated from the newest node available when it
                        arrived, as estimator_node publishes /odometry (graph only; metrics.json
                        "ate_odometry_m", null for the other estimators)
  DIR/timing.json       per-update time [ms]
  DIR/problem/          the exact problem for other solvers (docs/problem_format.md; graph and gtsam only)
With a baseline (pf, eskf, multilateration) smoothed_tum.txt and online_tum.txt both hold the filter's own
estimates (10 Hz epochs; multilateration: the 5 Hz fixes, position only). metrics.json has the same keys for every
estimator plus "estimator", "evaluation" (ATE, E_x/E_y/E_z, rotation RMSE, RPE consecutive / 1 s; rotation
entries null without an attitude), "has_orientation", "diagnostics", "cpu_s" and "max_rss_kb" (this process).

Options:
  --data DIR          EuRoC ASL folder (mav0/ layout, or the flat imu0.csv + groundtruth files), or a UTIL UWB
                      folder (imu.csv, gt_pose.csv, anchors.csv, twr.csv / tdoa.csv; docs/util_uwb.md: its
                      recorded ranges are used, the run starts at the airborne part and is evaluated on it);
                      default: the embedded synthetic flight (generated with --seed into DIR/data)
  --bs-file FILE      deployment file: the base stations (default: config/base_stations.yaml, the paper's five;
                      with a UTIL folder: its anchors.csv, anchor a as station a + 1)
  --true-bs-file FILE the stations the ranges are generated from (a deployment file with the ids of --bs-file);
                      the estimator still gets --bs-file's positions, e.g. a survey perturbed from these, with
                      position_sigma_m for calibration. metrics.json "bs_position_estimates" then also has each
                      station's "true_m" and "error_m", and "bs_position_rms_error_m" {"deployed", "estimated"}.
                      Not with recorded ranges (UTIL)
  --config FILE       settings file (e.g. config/util_uwb.yaml): "key: value" lines with the keys of --set, and
                      under "offline_run:" range_sigma_m, groundtruth_latency_s, airborne_height_m; --set and
                      the flags win over it
  --num-bs K          use the first K base stations of --bs-file (default: all of them)
  --range-sigma S     Gaussian range noise [m] (default 0.18); with recorded ranges (UTIL) their assumed sigma
  --seed N            seed of the range noise (and of the synthetic flight) (default 1)
  --scenario NAME     5G NR TOA ranges from the signal layer instead of Gaussian noise: quadriga_industrial_los,
                      3gpp_38901_indoor_los or mmmagic_indoor_los (config/scenarios/NAME.yaml)
  --mode paper|refined  TOA detector with --scenario (default paper)
  --measurement-type T  Gaussian ranges only (with --scenario: its measurement_type): toa (default), tdoa (each
                      station but the first against the first: the difference of the two noisy ranges, sigma
                      sqrt(2) S) or pseudorange (the range plus a receiver clock of --rx-clock); the graph needs
                      --set clock_model=two_state for pseudoranges (docs/measurement_models.md)
  --rx-clock OFF,DRIFT  pseudoranges: the receiver clock at the first epoch [m] and its drift [m/s], without clock
                      noise (default 300,0.03: 1 us and 0.1 ppm)
  --duration S        use only the first S seconds of the flight (default: all)
  --imu-noise-scale X synthetic flight only: its IMU white noise and bias random walks are X times the ADIS16448
                      densities (default 1; the estimators keep their own noise settings)
  --relin-threshold X relinearisation threshold of the smoother (default 0.1)
  --integration-sigma X  IMU integration uncertainty density (default 1e-4)
  --estimator NAME    graph (default), pf (MRPT particle filter), eskf (error-state Kalman filter),
                      multilateration (per-epoch Gauss-Newton), gtsam (GTSAM iSAM2 on the dumped problem, with
                      the project's .venv/bin/python; falls back to QR if Cholesky throws); docs/baselines.md
  --set KEY=VALUE     an estimator setting (repeatable; the keys of its ROS parameters), e.g. --set particles=2000
                      or, for the graph, --set range_gate_sigmas=4; an unknown
                      key is an error that lists the valid ones
  --fault SPEC        inject faults (sim/faults.h; docs/faults.md): e.g. outliers=0.2:2:20,
                      outage=1+2@30:40, imu_gap=50:1, random_imu_gaps=30:0.1:1.65, gt_gap=60:5, shuffle_imu=0.01,
                      seed=N; applied to the data before the flight is cut and fed, and to the generated ranges.
                      metrics.json gets "faults" (the spec, what was removed or changed, every IMU gap applied);
                      the ATE is still computed against the complete ground truth
  --batch-check       also solve the final graph with batch Levenberg-Marquardt and report the difference
  --quiet             no progress output
  -h, --help          this text
)";

struct Args {
  std::string data, out, scenario, mode = "paper";
  std::string bs_file = TIL_DEFAULT_BS_FILE;
  std::string true_bs_file;  // empty: ranges from bs_file's positions
  bool bs_file_given = false, sigma_given = false;
  std::string config;
  double gt_latency_s = 0.004;  // UTIL: the ground truth's lag behind the IMU (UtilUwbOptions)
  double airborne_height_m = 0.1;  // UTIL: airborne above floor + this (eval::airborneSpan)
  int num_bs = 0;  // 0: all stations of bs_file
  double sigma = 0.18;
  std::string mtype;  // --measurement-type (Gaussian ranges)
  double rx_clock_offset_m = 300.0, rx_clock_drift_mps = 0.03;
  unsigned long long seed = 1;
  double duration = 0.0;
  double imu_noise_scale = 1.0;
  double relin = 0.1;
  double integration_sigma = 1e-4;
  bool batch_check = false, quiet = false;
  std::string estimator = "graph";
  std::map<std::string, std::string> settings;
  std::map<std::string, std::string> config_settings;
  std::map<std::string, std::string> baseline_settings;  // the --set keys of the chosen baseline's own table  // from --config (graph / sequencer keys only)
  pipeline::FaultSpec faults;
};

[[noreturn]] void usageError(const std::string& msg) {
  std::cerr << "offline_run: " << msg << "\n(see --help)\n";
  std::exit(2);
}

double toDouble(const std::string& flag, const char* v) {
  char* end = nullptr;
  const double x = std::strtod(v, &end);
  if (end == v || *end != '\0' || !std::isfinite(x)) usageError(flag + " needs a number, got '" + v + "'");
  return x;
}

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string f = argv[i];
    auto val = [&]() -> const char* {
      if (i + 1 >= argc) usageError(f + " needs a value");
      return argv[++i];
    };
    if (f == "-h" || f == "--help") {
      std::cout << kUsage;
      std::exit(0);
    } else if (f == "--data") a.data = val();
    else if (f == "--out") a.out = val();
    else if (f == "--num-bs") {
      const double k = toDouble(f, val());
      if (k != std::floor(k) || k < 1 || k > 1000) usageError("--num-bs must be a positive integer");
      a.num_bs = int(k);
    } else if (f == "--bs-file") a.bs_file = val(), a.bs_file_given = true;
    else if (f == "--true-bs-file") a.true_bs_file = val();
    else if (f == "--config") a.config = val();
    else if (f == "--range-sigma") {
      a.sigma = toDouble(f, val());
      a.sigma_given = true;
      if (!(a.sigma > 0)) usageError("--range-sigma must be positive");
    } else if (f == "--seed") {
      const double s = toDouble(f, val());
      if (s < 0 || s != std::floor(s)) usageError("--seed must be a non-negative integer");
      a.seed = (unsigned long long)s;
    } else if (f == "--scenario") a.scenario = val();
    else if (f == "--measurement-type") {
      a.mtype = val();
      MeasurementType t;
      if (!parseMeasurementType(a.mtype, &t) || t == MeasurementType::kRtt)
        usageError("--measurement-type must be toa, tdoa or pseudorange, got '" + a.mtype + "'");
    } else if (f == "--rx-clock") {
      const std::string v = val();
      const auto c = v.find(',');
      if (c == std::string::npos) usageError("--rx-clock needs OFFSET_M,DRIFT_MPS, got '" + v + "'");
      a.rx_clock_offset_m = toDouble(f, v.substr(0, c).c_str());
      a.rx_clock_drift_mps = toDouble(f, v.substr(c + 1).c_str());
    }
    else if (f == "--mode") {
      a.mode = val();
      if (a.mode != "paper" && a.mode != "refined") usageError("--mode must be paper or refined");
    } else if (f == "--duration") a.duration = toDouble(f, val());
    else if (f == "--imu-noise-scale") a.imu_noise_scale = toDouble(f, val());
    else if (f == "--relin-threshold") a.relin = toDouble(f, val());
    else if (f == "--integration-sigma") a.integration_sigma = toDouble(f, val());
    else if (f == "--estimator") {
      a.estimator = val();
      if (a.estimator != "graph" && a.estimator != "pf" && a.estimator != "eskf" && a.estimator != "multilateration" &&
          a.estimator != "gtsam")
        usageError("--estimator must be graph, pf, eskf, multilateration or gtsam");
    } else if (f == "--set") {
      const std::string kv = val();
      const auto eq = kv.find('=');
      if (eq == std::string::npos || eq == 0) usageError("--set needs KEY=VALUE, got '" + kv + "'");
      a.settings[kv.substr(0, eq)] = kv.substr(eq + 1);
    } else if (f == "--fault") {
      const std::string spec = val();
      try {
        a.faults = pipeline::FaultSpec::parse(spec);
      } catch (const std::exception& e) {
        usageError("--fault: " + std::string(e.what()));
      }
    } else if (f == "--batch-check") a.batch_check = true;
    else if (f == "--quiet") a.quiet = true;
    else usageError("unknown option '" + f + "'");
  }
  if (a.out.empty()) usageError("--out DIR is required");
  if (!a.mtype.empty() && !a.scenario.empty())
    usageError("--measurement-type applies to Gaussian ranges; with --scenario the scenario's measurement_type is used");
  if (a.config.empty() && !a.data.empty() && isUtilUwbFolder(a.data)) {
    // A UTIL UWB folder: the shipped settings of its ranging kind, the same for every flight (docs/util_uwb.md).
    a.config = std::string(TIL_SOURCE_DIR) + "/config/" + utilUwbSettingsFile(a.data);
    if (!a.quiet) std::cerr << "offline_run: settings " << a.config << "\n";
  }
  if (!a.config.empty()) {
    // Settings file: the --set keys and a few of this tool's; what the command line gives wins.
    YAML::Node root;
    try {
      root = YAML::LoadFile(a.config);
    } catch (const std::exception& e) {
      usageError("--config " + a.config + ": " + e.what());
    }
    if (!root.IsMap()) usageError("--config " + a.config + ": expected a map of key: value");
    YAML::Node own = root["offline_run"];
    if (own && !own.IsMap()) usageError("--config " + a.config + ": offline_run: must be a map");
    for (const auto& kv : own ? own : YAML::Node(YAML::NodeType::Map)) {
      const std::string k = kv.first.as<std::string>();
      const std::string v = kv.second.IsScalar() ? kv.second.as<std::string>() : std::string();
      const std::string where = "--config " + a.config + ": offline_run: " + k;
      if (k == "range_sigma_m") {
        if (!a.sigma_given) a.sigma = toDouble(where, v.c_str());
      } else if (k == "groundtruth_latency_s") {
        a.gt_latency_s = toDouble(where, v.c_str());
      } else if (k == "airborne_height_m") {
        a.airborne_height_m = toDouble(where, v.c_str());
      } else {
        usageError(where + ": unknown key (range_sigma_m, groundtruth_latency_s, airborne_height_m)");
      }
    }
    for (const auto& kv : root) {
      const std::string k = kv.first.as<std::string>();
      if (k == "offline_run") continue;
      std::string v;
      if (kv.second.IsSequence()) {
        for (size_t i = 0; i < kv.second.size(); ++i) v += (i ? "," : "") + kv.second[i].as<std::string>();
      } else if (kv.second.IsScalar()) {
        v = kv.second.as<std::string>();
      } else {
        usageError("--config " + a.config + ": key '" + k + "' needs a scalar or a list");
      }
      if (!a.settings.count(k)) a.config_settings[k] = v;
    }
    if (!(a.sigma > 0)) usageError("--config: range_sigma_m must be positive");
  }
  if (!a.settings.empty() && a.estimator == "gtsam")
    usageError("--set does not apply to --estimator gtsam (it solves the dumped problem of the default graph)");
  if (a.batch_check && a.estimator != "graph") usageError("--batch-check applies to --estimator graph only");
  return a;
}

// Summary of a sample (update times [ms], group counts), eval::timingStats' definitions; zeros without samples
// (the files have always held 0 there).
struct Stats {
  double mean = 0, median = 0, p95 = 0, max = 0, total_s = 0;
};
Stats stats(const std::vector<double>& v) {
  Stats s;
  if (v.empty()) return s;
  const eval::TimingStats t = eval::timingStats(v);
  s.mean = t.mean_ms;
  s.median = t.median_ms;
  s.p95 = t.p95_ms;
  s.max = t.max_ms;
  s.total_s = t.sum_s;
  return s;
}

// Pairs of est with the ground truth; none when either is empty or they do not overlap in time (e.g. an estimator
// that refused every range has its initial state alone, before a self-initialised flight's airborne part).
std::vector<eval::PosePair> pairsOf(const Trajectory& est, const Trajectory& gt, const eval::AssociationOptions& ao) {
  if (est.empty() || gt.empty()) return {};
  try {
    return eval::associate(est, gt, ao);
  } catch (const std::invalid_argument&) {
    return {};
  }
}
// Position errors of est (count 0 and NaN ATE without pairs).
eval::PositionErrors errorsOf(const Trajectory& est, const Trajectory& gt, const eval::AssociationOptions& ao) {
  const auto pairs = pairsOf(est, gt, ao);
  if (pairs.empty()) {
    eval::PositionErrors e;
    e.ate_rmse_m = e.max_m = NAN;
    return e;
  }
  return eval::positionErrors(pairs);
}


// The evaluation record of one trajectory (eval::evaluationRecord, docs/evaluation.md): unaligned, nearest ground
// truth in 20 ms; null without an estimate.
Json evaluation(const Trajectory& est, const Trajectory& gt, bool has_orientation, const eval::AssociationOptions& ao) {
  if (pairsOf(est, gt, ao).empty()) return nullptr;
  eval::EvaluationOptions eo;
  eo.association = ao;
  return eval::evaluationRecord(eval::evaluateTrajectory(est, gt, eo), has_orientation);
}

// What the trajectories are evaluated against: the whole ground truth with nearest-pose association (EuRoC and
// synthetic flights, as the paper), or a UTIL flight's airborne part with interpolated ground truth.
struct EvalSetup {
  Trajectory gt;
  eval::AssociationOptions ao;  // nearest ground-truth pose within 20 ms by default
  double faults_t0_s = 0.0;     // the fault windows' origin: the first ground-truth pose of the run's data
  Json extra = Json::object();  // more metrics.json keys (UTIL: airborne_s, uwb)
};

Json statsJson(const Stats& s, bool with_median = true) {
  Json j{{"mean", jsonNumber(s.mean)}};
  if (with_median) j["median"] = jsonNumber(s.median);
  j["max"] = jsonNumber(s.max);
  return j;
}

struct Usage {
  double cpu_s = 0.0;
  long max_rss_kb = 0;
};
Usage usage(int who) {
  rusage ru{};
  getrusage(who, &ru);
  Usage u;
  u.cpu_s = ru.ru_utime.tv_sec + ru.ru_utime.tv_usec * 1e-6 + ru.ru_stime.tv_sec + ru.ru_stime.tv_usec * 1e-6;
  u.max_rss_kb = ru.ru_maxrss;
  return u;
}

// Everything an estimator run reports, in offline_run's metrics.json layout (the graph's keys, for any estimator:
// the smoother's own statistics stay zero for the baselines).
struct RunReport {
  std::string estimator;
  Trajectory trajectory, online;
  Trajectory odometry;  // IMU-rate odometry (graph only)
  std::vector<double> update_ms;
  std::map<std::string, size_t> rejected;
  std::map<std::string, double> diagnostics;
  bool has_orientation = true;
  size_t num_nodes = 0, num_range_factors = 0;
  Stats reeliminated_groups, relinearized_variables;
  int refine_iterations = 0;
  double refine_ms = 0.0;
  size_t updates_damped = 0, updates_failed = 0;
  Json batch_check;  // the graph with --batch-check: status and differences; null otherwise
  Usage use;
  pipeline::FaultCounts faults;
  size_t epochs_skipped_gt_gap = 0;
  std::vector<pipeline::IntegrityRow> integrity;  // after each update (empty: no verdict)
  size_t reinitialisations = 0;
  std::vector<int> suspect_stations, excluded_stations;
  Json extra = Json::object();  // more keys at the end (gtsam_factorization)
};

// metrics.json "integrity" (null without a verdict), and with ground truth how the verdict held against it: the
// share of the airborne time in ok, and the online poses more than 1 m off that no non-ok state preceded within
// 2 s (the issue's integrity targets).
Json integrityJson(const EvalSetup& ev, const RunReport& r) {
  if (r.integrity.empty()) return nullptr;
  const double t_end = r.online.empty() ? r.integrity.back().t_s : r.online.back().t_s;
  const pipeline::IntegritySummary s = pipeline::summarizeIntegrity(r.integrity, t_end);
  Json j{{"time_s", s.time_s},
         {"alarms", s.alarms},
         {"final_state", s.final_state},
         {"ever_ok", s.ever_ok},
         {"reinitialisations", r.reinitialisations},
         {"suspect_stations", r.suspect_stations},
         {"excluded_stations", r.excluded_stations}};
  // A searched heading that the data did not decide (heading_search.h): null without a search.
  const auto hd = r.diagnostics.find("heading_determined");
  j["heading_determined"] = hd == r.diagnostics.end() ? Json(nullptr) : Json(hd->second > 0.5);
  j["ok_fraction_airborne"] = nullptr;
  j["errors_over_1m"] = nullptr;
  j["unflagged_errors_over_1m"] = nullptr;
  if (ev.gt.size() < 2) return j;
  // The airborne part the run covered (a --duration run ends before the flight does).
  const double a = ev.gt.front().t_s, b = std::min(ev.gt.back().t_s, t_end);
  double ok = 0.0;
  for (size_t i = 0; i < r.integrity.size(); ++i) {
    const double t0 = std::max(a, r.integrity[i].t_s);
    const double t1 = std::min(b, i + 1 < r.integrity.size() ? r.integrity[i + 1].t_s : t_end);
    if (t1 > t0 && r.integrity[i].state == pipeline::IntegrityState::kOk) ok += t1 - t0;
  }
  j["ok_fraction_airborne"] = jsonNumber(b > a ? ok / (b - a) : NAN);
  size_t unflagged = 0, over = 0;
  if (!r.online.empty()) {
    for (const auto& pp : pairsOf(r.online, ev.gt, ev.ao)) {
      if ((pp.est.p_body_in_world - pp.gt.p_body_in_world).norm() <= 1.0) continue;
      ++over;
      bool flagged = false;
      for (const auto& row : r.integrity)
        if (row.t_s >= pp.t_s - 2.0 && row.t_s <= pp.t_s && row.state != pipeline::IntegrityState::kOk) flagged = true;
      unflagged += !flagged;
    }
  }
  j["errors_over_1m"] = over;
  j["unflagged_errors_over_1m"] = unflagged;
  return j;
}

void writeIntegrityCsv(const std::string& path, const std::vector<pipeline::IntegrityRow>& rows) {
  std::ofstream f(path);
  if (!f) throw std::runtime_error("cannot write " + path);
  f << "t_s,state,statistic\n";
  f << std::setprecision(10);
  for (const auto& r : rows) f << r.t_s << "," << pipeline::toString(r.state) << "," << r.statistic << "\n";
}

// metrics.json "faults": the spec as text, the counts and every IMU gap applied (relative to the first
// ground-truth pose, t0_s; the windows scripts/fault_suite measures recovery from).
Json faultsJson(const pipeline::FaultSpec& spec, const pipeline::FaultCounts& c) {
  Json gaps = Json::array();
  for (const auto& w : c.imu_gaps) gaps.push_back({{"start_s", jsonNumber(w.start_s)}, {"duration_s", jsonNumber(w.duration_s)}});
  return {{"spec", spec.str()},
          {"imu_removed", c.imu_removed},
          {"imu_swapped", c.imu_swapped},
          {"gt_removed", c.gt_removed},
          {"ranges_outlier", c.ranges_outlier},
          {"ranges_outage", c.ranges_outage},
          {"imu_gaps", gaps}};
}

// Writes smoothed_tum.txt, online_tum.txt, metrics.json and timing.json of a run into a.out.
void writeReport(const Args& a, const std::string& data_desc, const EvalSetup& ev, const RunReport& r) {
  writeTum(a.out + "/smoothed_tum.txt", r.trajectory);
  writeTum(a.out + "/online_tum.txt", r.online);
  if (!r.odometry.empty()) writeTum(a.out + "/odometry_tum.txt", r.odometry);
  if (!r.integrity.empty()) writeIntegrityCsv(a.out + "/integrity.csv", r.integrity);
  const Trajectory& gt = ev.gt;
  const bool have_gt = !gt.empty();  // a flight without ground truth: no evaluation
  const eval::AssociationOptions& ao = ev.ao;
  eval::PositionErrors es, eo;
  if (have_gt && !r.trajectory.empty()) es = errorsOf(r.trajectory, gt, ao);
  if (have_gt && !r.online.empty()) eo = errorsOf(r.online, gt, ao);
  const Stats st = stats(r.update_ms);
  // An estimator that produced nothing beyond the given initial state (e.g. multilateration with too few BSs)
  // has no ATE: null, not the zero error of the initial state.
  const bool no_estimate = r.online.empty() || !have_gt;
  Json js;
  js["estimator"] = r.estimator;
  js["data"] = data_desc;
  js["bs_file"] = a.bs_file;
  js["num_bs"] = a.num_bs;
  js["range_sigma_m"] = a.sigma;
  js["seed"] = a.seed;
  js["range_source"] = a.scenario.empty() ? std::string("gaussian") + (a.mtype.empty() || a.mtype == "toa" ? "" : "/" + a.mtype)
                                          : a.scenario + "/" + a.mode;
  js["num_nodes"] = r.num_nodes;
  js["num_range_factors"] = r.num_range_factors;
  js["ate_smoothed_m"] = jsonNumber(no_estimate ? NAN : es.ate_rmse_m);
  js["ate_online_m"] = jsonNumber(no_estimate ? NAN : eo.ate_rmse_m);
  js["ate_odometry_m"] = nullptr;
  if (have_gt && !r.odometry.empty())
    js["ate_odometry_m"] = jsonNumber(errorsOf(r.odometry, gt, ao).ate_rmse_m);
  js["rmse_xyz_smoothed_m"] = jsonVec3(es.rmse_xyz_m);
  js["rmse_xyz_online_m"] = jsonVec3(eo.rmse_xyz_m);
  js["max_error_smoothed_m"] = jsonNumber(es.max_m);
  js["timing_ms"] = {{"mean", jsonNumber(st.mean)},
                     {"median", jsonNumber(st.median)},
                     {"p95", jsonNumber(st.p95)},
                     {"max", jsonNumber(st.max)}};
  js["timing_total_s"] = jsonNumber(st.total_s);
  js["reeliminated_groups"] = statsJson(r.reeliminated_groups);
  js["relinearized_variables"] = statsJson(r.relinearized_variables, false);
  js["final_refinement"] = {{"iterations", r.refine_iterations}, {"time_ms", jsonNumber(r.refine_ms)}};
  js["updates_damped"] = r.updates_damped;
  js["updates_failed"] = r.updates_failed;
  js["rejected_inputs"] = Json::object();
  for (const auto& kv : r.rejected) js["rejected_inputs"][kv.first] = kv.second;
  js["ranges_skipped_gt_gap"] = r.epochs_skipped_gt_gap;  // TOA epochs without ranges (ground-truth gap)
  js["faults"] = faultsJson(a.faults, r.faults);
  js["faults"]["t0_s"] = jsonNumber(ev.faults_t0_s);  // the fault windows' origin: the first ground-truth pose
  if (!r.batch_check.is_null()) js["batch_check"] = r.batch_check;
  js["has_orientation"] = r.has_orientation;
  js["evaluation"] = evaluation(no_estimate ? Trajectory{} : r.trajectory, gt, r.has_orientation, ao);
  js["evaluation_online"] = evaluation(have_gt ? r.online : Trajectory{}, gt, r.has_orientation, ao);
  js["integrity"] = integrityJson(ev, r);
  js["diagnostics"] = Json::object();
  for (const auto& kv : r.diagnostics) js["diagnostics"][kv.first] = jsonNumber(kv.second);
  js["cpu_s"] = jsonNumber(r.use.cpu_s);
  js["max_rss_kb"] = r.use.max_rss_kb;
  js.update(ev.extra);
  js.update(r.extra);
  writeJsonFile(a.out + "/metrics.json", js);
  writeJsonFile(a.out + "/timing.json", Json{{"per_update_ms", r.update_ms},
                                             {"mean_ms", jsonNumber(st.mean)},
                                             {"median_ms", jsonNumber(st.median)},
                                             {"p95_ms", jsonNumber(st.p95)},
                                             {"max_ms", jsonNumber(st.max)},
                                             {"total_s", jsonNumber(st.total_s)}});
}

// The console summary of a baseline's (or GTSAM's) run.
void printBaselineSummary(const Args& a, const EvalSetup& ev, const RunReport& r) {
  if (a.quiet) return;
  const Trajectory& gt = ev.gt;
  const eval::AssociationOptions& ao = ev.ao;
  eval::PositionErrors es, eo;
  if (!gt.empty() && !r.trajectory.empty()) es = errorsOf(r.trajectory, gt, ao);
  if (!gt.empty() && !r.online.empty()) eo = errorsOf(r.online, gt, ao);
  const Stats st = stats(r.update_ms);
  std::printf("%s: %zu updates\n", r.estimator.c_str(), r.update_ms.size());
  if (es.count == 0)
    std::printf("ATE n/a (no estimated pose matches the ground truth)\n");
  else
    std::printf("ATE %.4f m  (E_x %.4f  E_y %.4f  E_z %.4f)\n", es.ate_rmse_m, es.rmse_xyz_m.x(), es.rmse_xyz_m.y(),
                es.rmse_xyz_m.z());
  if (eo.count > 0) std::printf("ATE online %.4f m\n", eo.ate_rmse_m);
  std::printf("update time: mean %.3f ms, median %.3f ms, p95 %.3f ms, max %.3f ms, total %.3f s\n", st.mean,
              st.median, st.p95, st.max, st.total_s);
  size_t rej = 0;
  for (const auto& kv : r.rejected) rej += kv.second;
  std::printf("rejected inputs / faults: %zu; results in %s\n", rej, a.out.c_str());
}

// Exit code of a finished run: 1 (with the reason on stderr) when there is no estimate from the data to evaluate,
// e.g. from an estimator that models none of the data's measurement types: the outputs are written, but there is
// no result.
// A position error beyond this is a lost estimate, not an inaccurate one: larger than any room or hall the tools
// are meant for (the V1_01 room is 8 m across, the factory hall environment 40 m) [m].
constexpr double kDivergedErrorM = 1000.0;

// An estimate the estimator itself does not trust is no result either: lost at the end, or never ok.
int integrityExitCode(const RunReport& r) {
  if (r.integrity.empty()) return 0;
  const auto s = pipeline::summarizeIntegrity(r.integrity, r.integrity.back().t_s);
  if (s.final_state == "lost") {
    std::cerr << "offline_run: error: " << r.estimator << ": the estimate was lost at the end of the run (integrity)\n";
    return 1;
  }
  if (!s.ever_ok) {
    std::cerr << "offline_run: error: " << r.estimator << ": the estimate was never trusted (integrity never ok)\n";
    return 1;
  }
  return 0;
}

int evaluatedExitCode(const EvalSetup& ev, const RunReport& r) {
  if (integrityExitCode(r) != 0) return 1;
  if (ev.gt.empty()) {
    // No ground truth: the estimate cannot be evaluated, only its own integrity (above) and its use of the data.
    if (!r.update_ms.empty() && r.num_range_factors > 0) return 0;
    std::cerr << "offline_run: error: " << r.estimator << " gave no estimate from the ranges\n";
    return 1;
  }
  const size_t n = pairsOf(r.trajectory, ev.gt, ev.ao).size();
  size_t unsupported = 0;
  const auto it = r.rejected.find("range_type_unsupported");
  if (it != r.rejected.end()) unsupported = it->second;
  // No update (a filter that refused every measurement: its trajectory is the initial state alone), a graph
  // without a single range factor (IMU dead reckoning), or a baseline that refused every range it was given as of a
  // type it does not model (the PF on TDOA: its updates are IMU propagation alone; a baseline's num_range_factors
  // counts the ranges given to it) is not an estimate from the data either.
  // (A baseline that refused most of the ranges it was given as unsupported ran on the IMU: the ranges before a
  // self-initialised start are given but never reach it, so "all refused" is "at least half refused".)
  const bool used_data = !r.update_ms.empty() && (r.estimator != "graph" || r.num_range_factors > 0) &&
                         (r.estimator == "graph" || r.num_range_factors == 0 || 2 * unsupported < r.num_range_factors);
  if (n > 0 && used_data) {
    // A diverged estimate (e.g. the ESKF counting eskf_diverged) is written, but it is no result either.
    const auto e = errorsOf(r.trajectory, ev.gt, ev.ao);
    if (std::isfinite(e.ate_rmse_m) && e.max_m < kDivergedErrorM) return 0;
    std::cerr << "offline_run: error: " << r.estimator << " diverged: its largest position error is " << e.max_m
              << " m (the limit for a result is " << kDivergedErrorM << " m)\n";
    return 1;
  }
  std::cerr << "offline_run: error: " << r.estimator << " gave no estimate to evaluate";
  if (unsupported > 0) std::cerr << " (" << unsupported << " measurements of a type it does not model were refused)";
  std::cerr << "\n";
  return 1;
}

// GTSAM iSAM2 (tools/gtsam_isam2.py) on the problem the graph run just dumped into OUT/problem.
RunReport runGtsam(const Args& a, const std::map<std::string, size_t>& rejected, const pipeline::FaultCounts& faults,
                   size_t epochs_skipped_gt_gap) {
  const std::string py = std::string(TIL_SOURCE_DIR) + "/.venv/bin/python";
  if (!fs::exists(py)) throw std::runtime_error("--estimator gtsam needs " + py + " (scripts/install_deps creates it)");
  RunReport r;
  r.estimator = "gtsam";
  r.rejected = rejected;
  r.faults = faults;
  r.epochs_skipped_gt_gap = epochs_skipped_gt_gap;
  std::string fact;
  int rc = 0;
  const Usage before = usage(RUSAGE_CHILDREN);
  for (const std::string f : {"CHOLESKY", "QR"}) {
    const std::string cmd = "'" + py + "' '" + std::string(TIL_SOURCE_DIR) + "/tools/gtsam_isam2.py' '" + a.out +
                            "/problem' --out '" + a.out + "/gtsam' --factorization " + f + " --quiet";
    rc = std::system(cmd.c_str());
    fact = f;
    if (WIFEXITED(rc) && WEXITSTATUS(rc) == 0) break;
    if (!(WIFEXITED(rc) && WEXITSTATUS(rc) == 3)) throw std::runtime_error("gtsam_isam2.py failed: " + cmd);
    if (!a.quiet) std::cerr << "offline_run: GTSAM iSAM2 with " << f << " threw; trying the next factorisation\n";
  }
  const Usage after = usage(RUSAGE_CHILDREN);
  r.use.cpu_s = after.cpu_s - before.cpu_s;
  r.use.max_rss_kb = after.max_rss_kb;
  r.trajectory = readTrajectory(a.out + "/gtsam/estimate_tum.txt");
  r.online = readTrajectory(a.out + "/gtsam/online_tum.txt");
  const std::string timing_path = a.out + "/gtsam/timing.json";
  const Json timing = readJsonFile(timing_path);
  if (!timing.is_object() || !timing.contains("per_update_ms") || !timing["per_update_ms"].is_array())
    throw std::runtime_error(timing_path + ": no \"per_update_ms\" list");
  for (const auto& v : timing["per_update_ms"]) {
    if (!v.is_number()) throw std::runtime_error(timing_path + ": \"per_update_ms\" holds a non-number: " + v.dump());
    r.update_ms.push_back(v.get<double>());
  }
  const bool failed = timing.contains("failed") && timing["failed"].is_boolean() && timing["failed"].get<bool>();
  r.num_nodes = r.trajectory.size();
  r.diagnostics["failed"] = failed ? 1.0 : 0.0;
  r.diagnostics["cholesky_threw"] = fact == "QR" ? 1.0 : 0.0;
  r.extra["gtsam_factorization"] = fact;
  return r;
}
MeasurementType mtypeOf(const Args& a) {
  MeasurementType t = MeasurementType::kToa;
  if (!a.mtype.empty()) parseMeasurementType(a.mtype, &t);  // checked by parse()
  return t;
}

// Gaussian ranges of another measurement type, from the TOA ranges of gaussianRangeSource (same draws): a TDOA of
// each station but the first against the first station of the epoch (d_bs - d_ref, the convention of types.h), or a
// pseudorange rho = d + c dt(t) with c dt(t) = offset + drift (t - t_first) (the clock model of
// docs/measurement_models.md, without its process noise).
pipeline::RangeSource asMeasurementType(pipeline::RangeSource toa, MeasurementType type, double offset_m,
                                        double drift_mps) {
  if (type == MeasurementType::kToa) return toa;
  return [=](const Trajectory& gt, const std::vector<double>& epochs, const std::vector<StationConfig>& stations) {
    std::vector<RangeMeasurement> in = toa(gt, epochs, stations), out;
    if (in.empty()) return out;
    if (type == MeasurementType::kPseudorange) {
      const double t0 = in.front().t_s;
      for (auto r : in) {
        r.type = MeasurementType::kPseudorange;
        r.range_m += offset_m + drift_mps * (r.t_s - t0);
        out.push_back(r);
      }
      return out;
    }
    const int ref_id = stations.front().bs.id;
    for (size_t i = 0; i < in.size();) {  // gaussianRangeSource: the ranges of one epoch are consecutive
      size_t j = i;
      while (j < in.size() && in[j].t_s == in[i].t_s) ++j;
      const RangeMeasurement* ref = nullptr;
      for (size_t k = i; k < j; ++k)
        if (in[k].bs_id == ref_id) ref = &in[k];
      for (size_t k = i; ref && k < j; ++k) {
        if (in[k].bs_id == ref_id) continue;
        RangeMeasurement r = in[k];
        r.type = MeasurementType::kTdoa;
        r.ref_bs_id = ref_id;
        r.range_m = in[k].range_m - ref->range_m;
        r.true_range_m = in[k].true_range_m - ref->true_range_m;
        r.sigma_m = std::hypot(in[k].sigma_m, ref->sigma_m);
        out.push_back(r);
      }
      i = j;
    }
    return out;
  };
}

}  // namespace

int main(int argc, char** argv) {
  Args a = parse(argc, argv);
  try {
    fs::create_directories(a.out);
    {
      std::ofstream probe(a.out + "/.write_test");
      if (!probe) throw std::runtime_error("output directory " + a.out + " is not writable");
    }
    fs::remove(a.out + "/.write_test");
    Dataset data;
    std::string data_desc;
    bool util = false;
    if (a.data.empty()) {
      synthetic::FlightOptions fo;
      fo.seed = a.seed;
      if (!(a.imu_noise_scale > 0.0) || !std::isfinite(a.imu_noise_scale))
        throw std::invalid_argument("--imu-noise-scale must be positive and finite");
      fo.noise.gyro_noise_density *= a.imu_noise_scale;
      fo.noise.acc_noise_density *= a.imu_noise_scale;
      fo.noise.gyro_random_walk *= a.imu_noise_scale;
      fo.noise.acc_random_walk *= a.imu_noise_scale;
      const auto flight = synthetic::generateFlight(fo);
      synthetic::writeFlight(a.out + "/data", flight);
      data = flight.dataset;
      data_desc = "synthetic flight (seed " + std::to_string(a.seed) + ", " + a.out + "/data)";
    } else {
      if (a.imu_noise_scale != 1.0) throw std::invalid_argument("--imu-noise-scale applies to the synthetic flight only");
      util = findDataset(a.data).layout == DatasetLayout::kUtilUwb;
      if (!util) data = loadDataset(a.data);
      data_desc = a.data;
    }
    pipeline::OfflineOptions opt;
    EvalSetup ev;
    if (util && !a.true_bs_file.empty())
      throw std::invalid_argument("--true-bs-file: " + a.data + " has recorded ranges; the option applies to generated ones");
    if (util && !a.mtype.empty())
      usageError("--measurement-type applies to generated Gaussian ranges; " + a.data +
                 " is a UTIL UWB folder with recorded ranges");
    if (util) {
      // A UTIL UWB flight: its IMU, ground truth (stamps minus the latency), anchors and recorded ranges. The run
      // starts at the airborne part's first pose (initialised from the ground truth there) and is evaluated on the
      // airborne part, against ground truth interpolated at the estimate's stamps.
      UtilUwbOptions uo;
      uo.range_sigma_m = a.sigma;
      uo.groundtruth_latency_s = a.gt_latency_s;
      const UtilUwbDataset u = loadUtilUwb(a.data, uo);
      for (const auto& w : u.warnings) std::cerr << "offline_run: warning: " << w << "\n";
      // init_mode auto (the shipped UWB settings): the whole recording from its first IMU sample, no ground truth
      // at run time; the ground truth, when the folder has it, only evaluates the airborne part. Otherwise (e.g.
      // --set init_mode=ground_truth) the run starts at the airborne part from the ground truth, as before.
      const auto setting = [&](const std::string& k) {
        return a.settings.count(k) ? a.settings.at(k) : a.config_settings.count(k) ? a.config_settings.at(k) : "";
      };
      const bool self_init = setting("init_mode") == "auto";
      std::optional<std::pair<double, double>> span;
      if (!u.data.groundtruth.empty()) span = eval::airborneSpan(u.data.groundtruth, a.airborne_height_m);
      if (!self_init && !span)
        throw std::invalid_argument(a.data + (u.data.groundtruth.empty() ? std::string(": no gt_pose.csv, and init_mode ") +
                                                                               "is not auto"
                                                                         : ": the ground truth never rises " +
                                                                               std::to_string(a.airborne_height_m) +
                                                                               " m above its floor level: no airborne part to run on"));
      if (self_init && !u.data.groundtruth.empty() && !span)
        std::cerr << "offline_run: warning: " << a.data << ": the ground truth never leaves the floor: no airborne "
                  << "part to evaluate\n";
      if (self_init) {
        data = u.data;
        data.groundtruth.clear();
        data.groundtruth_stamps_ns.clear();
      } else {
        data = pipeline::startAt(u.data, span->first);
      }
      opt.stations = a.bs_file_given ? loadStations(a.bs_file, a.num_bs) : firstStations(u.anchors, a.num_bs, u.anchors_path);
      if (!a.bs_file_given) a.bs_file = u.anchors_path;
      opt.recorded_ranges = u.twr.empty() ? u.tdoa : u.twr;
      opt.euroc_marker_roundtrip = false;
      if (span) ev.gt = eval::within(u.data.groundtruth, span->first, span->second);
      ev.ao.method = eval::Association::kInterpolate;
      ev.ao.max_dt_s = pipeline::kMaxGtGapS;  // in-flight ground-truth gaps reach 43 ms
      Json skipped = Json::object();
      for (const auto& kv : u.skipped) skipped[kv.first] = kv.second;
      ev.extra["range_source"] = std::string("util_uwb/") + (u.twr.empty() ? "tdoa" : "twr");
      ev.extra["airborne_s"] = span ? Json::array({jsonNumber(span->first), jsonNumber(span->second)}) : Json(nullptr);
      if (u.data.heights_path.empty() && !a.quiet)
        std::cerr << "offline_run: " << a.data << " has no tof.csv: the run goes on without downward ranges\n";
      ev.extra["uwb"] = {{"measurements", u.twr.empty() ? "tdoa" : "twr"},
                         {"heights", u.data.heights.size()},
                         {"ranges", opt.recorded_ranges->size()},
                         {"range_bias_applied", !rangeBiasesOf(opt.stations).empty()},
                         {"groundtruth_latency_s", jsonNumber(a.gt_latency_s)},
                         {"rows_skipped", skipped}};
    } else {
      opt.stations = loadStations(a.bs_file, a.num_bs);
      ev.gt = data.groundtruth;
    }
    ev.faults_t0_s = pipeline::startOf(data);
    a.num_bs = int(opt.stations.size());
    // --true-bs-file: the ranges come from these stations, the estimator gets opt.stations (same ids).
    std::map<int, StationConfig> truth;
    if (!a.true_bs_file.empty()) {
      std::map<int, StationConfig> all;
      for (const auto& s : loadStations(a.true_bs_file)) all[s.bs.id] = s;
      for (const auto& s : opt.stations) {
        const auto it = all.find(s.bs.id);
        if (it == all.end())
          throw std::invalid_argument("--true-bs-file " + a.true_bs_file + ": no station with id " +
                                      std::to_string(s.bs.id) + " (a station of " + a.bs_file + ")");
        truth[s.bs.id] = it->second;
      }
    }
    opt.duration_s = a.duration;
    opt.batch_check = a.batch_check;
    opt.record_problem = true;
    opt.estimator.smoother.relinearize_threshold = a.relin;
    opt.estimator.imu.integration_sigma = a.integration_sigma;
    // The graph's settings through its parameter table (the ROS node's keys), checked when the estimator is built.
    {
      // A key may be the graph's (also the baselines' node grid, input checks and IMU noise), the input
      // sequencer's, or the chosen baseline's own (handed to makeStreamEstimator, which checks it).
      const ParamTable t = opt.estimator.table();
      const ParamTable seq_table = opt.sequencer.table();
      std::vector<std::string> own;
      if (a.estimator != "graph" && a.estimator != "gtsam") own = pipeline::settingKeys(a.estimator);
      for (const auto& kv : a.settings) {
        const bool is_own = std::find(own.begin(), own.end(), kv.first) != own.end();
        try {
          if (t.has(kv.first)) t.set(kv.first, kv.second);
          else if (seq_table.has(kv.first)) seq_table.set(kv.first, kv.second);
          else if (!is_own) t.set(kv.first, kv.second);  // throws: lists the graph's keys
        } catch (const std::invalid_argument& e) {
          usageError(std::string("--set: ") + e.what());
        }
        if (is_own) a.baseline_settings[kv.first] = kv.second;
      }
      // --config: the graph's keys (which also give every baseline its node grid, input checks and IMU noise) and
      // the input sequencer's.
      ParamTable both = opt.estimator.table();
      both.add(opt.sequencer.table());
      for (const auto& kv : a.config_settings) {
        try {
          both.set(kv.first, kv.second);
        } catch (const std::invalid_argument& e) {
          usageError("--config " + a.config + ": " + e.what());
        }
      }
    }
    opt.faults = a.faults;
    size_t warnings = 0;
    auto warn = [&](const std::string& m) {
      ++warnings;
      std::cerr << "warning: " << m << "\n";
    };
    if (!a.quiet)
      std::cerr << "offline_run: " << data_desc << ", " << a.num_bs << " BSs, range sigma " << a.sigma << " m, seed "
                << a.seed << (a.faults.empty() ? std::string() : ", faults " + a.faults.str()) << "\n";
    pipeline::RangeSource source =
        a.scenario.empty() ? asMeasurementType(pipeline::gaussianRangeSource(a.sigma, a.seed), mtypeOf(a),
                                               a.rx_clock_offset_m, a.rx_clock_drift_mps)
                           : pipeline::toaRangeSource(std::string(TIL_SOURCE_DIR) + "/config/scenarios", a.scenario,
                                                      a.mode, a.seed);
    if (!truth.empty()) {
      std::vector<StationConfig> true_stations;
      for (const auto& s : opt.stations) true_stations.push_back(truth.at(s.bs.id));  // the order of --bs-file
      source = [inner = source, true_stations](const Trajectory& gt, const std::vector<double>& epochs,
                                               const std::vector<StationConfig>&) {
        return inner(gt, epochs, true_stations);
      };
    }
    if (a.estimator != "graph" && a.estimator != "gtsam") {
      auto est = pipeline::makeStreamEstimator(a.estimator, opt, a.baseline_settings, a.seed);
      est->setWarningHandler(warn);
      const auto sr = pipeline::runOfflineWith(data, opt, source, *est);
      RunReport r;
      r.estimator = a.estimator;
      r.trajectory = sr.trajectory;
      r.online = sr.online;
      r.update_ms = sr.update_ms;
      r.rejected = sr.rejected;
      r.faults = sr.faults;
      r.epochs_skipped_gt_gap = sr.epochs_skipped_gt_gap;
      r.diagnostics = sr.diagnostics;
      r.has_orientation = sr.has_orientation;
      r.num_nodes = sr.online.size();
      for (const auto& rm : sr.ranges) r.num_range_factors += rm.detected && std::isfinite(rm.range_m);
      r.use = usage(RUSAGE_SELF);
      writeReport(a, data_desc, ev, r);
      printBaselineSummary(a, ev, r);
      return evaluatedExitCode(ev, r);
    }
    const auto res = pipeline::runOffline(data, opt, source, warn,
                                          [&](const pipeline::Estimator& est) {
                                            pipeline::writeProblem(a.out + "/problem", est);
                                          });
    RunReport r;
    r.estimator = "graph";
    r.trajectory = res.smoothed;
    r.online = res.online;
    r.odometry = res.odometry;
    r.update_ms = res.update_ms;
    r.rejected = res.rejected;
    r.faults = res.faults;
    r.epochs_skipped_gt_gap = res.epochs_skipped_gt_gap;
    r.num_nodes = res.num_nodes;
    r.num_range_factors = res.num_range_factors;
    r.reeliminated_groups = stats(std::vector<double>(res.update_groups.begin(), res.update_groups.end()));
    r.relinearized_variables =
        stats(std::vector<double>(res.update_relinearized.begin(), res.update_relinearized.end()));
    r.refine_iterations = res.refine_iterations;
    r.refine_ms = res.refine_ms;
    r.updates_damped = res.damped_updates;
    r.updates_failed = res.failed_updates;
    r.integrity = res.integrity;
    r.reinitialisations = res.reinitialisations;
    r.suspect_stations = res.suspect_stations;
    r.excluded_stations = res.excluded_stations;
    r.diagnostics = res.diagnostics;
    // The graph's own estimates of the deployment (docs/measurement_models.md): range biases (only with
    // range_bias_model) and station positions beside the deployment file's.
    r.extra["range_bias_estimates_m"] = Json::object();
    for (const auto& kv : res.range_bias_estimates_m)
      r.extra["range_bias_estimates_m"][std::to_string(kv.first)] = jsonNumber(kv.second);
    r.extra["bs_position_estimates"] = Json::object();
    double se_deployed = 0.0, se_estimated = 0.0;
    for (const auto& st : opt.stations) {
      const auto it = res.bs_position_estimates_m.find(st.bs.id);
      if (it == res.bs_position_estimates_m.end()) continue;
      Json& j = r.extra["bs_position_estimates"][std::to_string(st.bs.id)];
      j = {{"position_m", jsonVec3(it->second)}, {"deployed_m", jsonVec3(st.bs.p_in_world)},
           {"shift_m", jsonNumber((it->second - st.bs.p_in_world).norm())}};
      if (truth.empty()) continue;
      const Vec3 p_true = truth.at(st.bs.id).bs.p_in_world;
      j["true_m"] = jsonVec3(p_true);
      j["error_m"] = jsonVec3(it->second - p_true);
      se_deployed += (st.bs.p_in_world - p_true).squaredNorm();
      se_estimated += (it->second - p_true).squaredNorm();
    }
    if (!truth.empty()) {
      const double n = double(opt.stations.size());
      r.extra["bs_position_rms_error_m"] = {{"deployed", jsonNumber(std::sqrt(se_deployed / n))},
                                            {"estimated", jsonNumber(std::sqrt(se_estimated / n))}};
    }
    // NLOS detection against the signal layer's LOS truth (docs/measurement_models.md, "NLOS detection"): the
    // flags at the final estimate, and "online" at the update that added each range. Without truth (Gaussian
    // ranges, recorded data) the counts are 0 and precision / recall null.
    const auto nlosJson = [](const pipeline::NlosDetection& d) {
      return Json{{"ranges_with_truth", d.ranges_with_truth}, {"true_positive", d.true_positive},
                  {"false_positive", d.false_positive},       {"false_negative", d.false_negative},
                  {"true_negative", d.true_negative},         {"precision", jsonNumber(d.precision())},
                  {"recall", jsonNumber(d.recall())}};
    };
    r.extra["nlos_detection"] = nlosJson(res.nlos_final);
    r.extra["nlos_detection"]["online"] = nlosJson(res.nlos_online);
    const eval::AssociationOptions& ao = ev.ao;
    if (res.batch_ran) {
      const auto eb = errorsOf(res.batch, ev.gt, ao);
      r.batch_check = {{"status", res.batch_status},
                       {"pos_rms_diff_m", jsonNumber(res.batch_pos_rms_diff_m)},
                       {"rot_rms_diff_deg", jsonNumber(res.batch_rot_rms_diff_deg)},
                       {"ate_batch_m", jsonNumber(eb.ate_rmse_m)}};
    }
    r.use = usage(RUSAGE_SELF);
    writeReport(a, data_desc, ev, r);
    const int graph_exit = evaluatedExitCode(ev, r);
    if (a.estimator == "gtsam") {
      const RunReport g = runGtsam(a, res.rejected, res.faults, res.epochs_skipped_gt_gap);
      writeReport(a, data_desc, ev, g);
      printBaselineSummary(a, ev, g);
      return evaluatedExitCode(ev, g);
    }
    if (!a.quiet) {
      const Stats st = stats(res.update_ms);
      std::printf("nodes %zu, range factors %zu\n", res.num_nodes, res.num_range_factors);
      if (!r.integrity.empty()) {
        const auto is = pipeline::summarizeIntegrity(r.integrity, res.online.empty() ? 0.0 : res.online.back().t_s);
        std::printf("integrity: ok %.1f s, degraded %.1f s, lost %.1f s; %zu alarm(s), %zu re-initialisation(s), "
                    "final %s\n", is.time_s.at("ok"), is.time_s.at("degraded"), is.time_s.at("lost"), is.alarms,
                    res.reinitialisations, is.final_state.c_str());
      }
      if (ev.gt.empty()) {
        std::printf("no ground truth: not evaluated; results in %s\n", a.out.c_str());
        return graph_exit;
      }
      const auto es = errorsOf(res.smoothed, ev.gt, ao);
      const auto eo = errorsOf(res.online, ev.gt, ao);
      std::printf("ATE smoothed %.4f m  (E_x %.4f  E_y %.4f  E_z %.4f)\n", es.ate_rmse_m, es.rmse_xyz_m.x(),
                  es.rmse_xyz_m.y(), es.rmse_xyz_m.z());
      std::printf("ATE online   %.4f m  (E_x %.4f  E_y %.4f  E_z %.4f)\n", eo.ate_rmse_m, eo.rmse_xyz_m.x(),
                  eo.rmse_xyz_m.y(), eo.rmse_xyz_m.z());
      if (!res.odometry.empty())
        std::printf("ATE odometry %.4f m  (IMU rate, %zu poses)\n",
                    errorsOf(res.odometry, ev.gt, ao).ate_rmse_m,
                    res.odometry.size());
      std::printf("update time: mean %.3f ms, median %.3f ms, p95 %.3f ms, max %.3f ms, total %.3f s\n", st.mean,
                  st.median, st.p95, st.max, st.total_s);
      if (res.batch_ran)
        std::printf("batch check (%s): position RMS diff %.2e m, rotation RMS diff %.2e deg\n", res.batch_status.c_str(),
                    res.batch_pos_rms_diff_m, res.batch_rot_rms_diff_deg);
      size_t rej = 0;
      for (const auto& kv : res.rejected) rej += kv.second;
      std::printf("rejected inputs: %zu; results in %s\n", rej, a.out.c_str());
    }
    return graph_exit;
  } catch (const std::exception& e) {
    std::cerr << "offline_run: error: " << e.what() << "\n";
    return 1;
  }
}
