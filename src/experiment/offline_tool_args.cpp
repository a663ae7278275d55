#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <iostream>

#include <yaml-cpp/yaml.h>

#include "toa_imu_localization/experiment/offline_tool.h"
#include "toa_imu_localization/io/dataset_io.h"

namespace til {
namespace pipeline {

const char* const kOfflineRunUsage = R"(Usage: scripts/offline_run [options] --out DIR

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
  --bs-ids I,J,...    use these base stations of --bs-file, in this order (the ROS nodes' bs_ids; not with
                      --num-bs)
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
                      multilateration (per-epoch Gauss-Newton), gtsam (GTSAM iSAM2 on the dumped problem of the
                      graph's run, with the project's .venv/bin/python; falls back to QR if Cholesky throws;
                      scripts/offline_run only); docs/baselines.md
  --gtsam-result DIR  with --estimator gtsam: write the report of the GTSAM estimate in DIR (estimate_tum.txt,
                      online_tum.txt, timing.json of tools/gtsam_isam2.py) for the problem in --out; the step
                      scripts/offline_run takes after the graph's run and the solve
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

namespace {

[[noreturn]] void usageError(const std::string& msg) { throw UsageError(msg); }

double toDouble(const std::string& flag, const char* v) { return numberArg(flag, v); }

}  // namespace

OfflineToolArgs parseOfflineToolArgs(int argc, const char* const* argv, const std::string& source_dir) {
  OfflineToolArgs a;
  a.source_dir = source_dir;
  a.bs_file = source_dir + "/config/base_stations.yaml";
  for (int i = 1; i < argc; ++i) {
    const std::string f = argv[i];
    auto val = [&]() -> const char* {
      if (i + 1 >= argc) usageError(f + " needs a value");
      return argv[++i];
    };
    if (f == "-h" || f == "--help") {
      a.help = true;
      return a;
    } else if (f == "--data") a.data = val();
    else if (f == "--out") a.out = val();
    else if (f == "--bs-ids") {
      const std::string v = val();
      size_t start = 0;
      while (start <= v.size()) {
        const size_t comma = std::min(v.find(',', start), v.size());
        const double id = toDouble(f, v.substr(start, comma - start).c_str());
        if (id != std::floor(id) || id < 0 || id > 1e6) usageError("--bs-ids needs station ids, got '" + v + "'");
        a.bs_ids.push_back(int(id));
        start = comma + 1;
      }
    } else if (f == "--num-bs") {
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
    } else if (f == "--gtsam-result") a.gtsam_result = val();
    else if (f == "--batch-check") a.batch_check = true;
    else if (f == "--quiet") a.quiet = true;
    else usageError("unknown option '" + f + "'");
  }
  if (a.out.empty()) usageError("--out DIR is required");
  if (!a.bs_ids.empty() && a.num_bs != 0) usageError("--bs-ids and --num-bs both choose the stations: give one of them");
  if (!a.mtype.empty() && !a.scenario.empty())
    usageError("--measurement-type applies to Gaussian ranges; with --scenario the scenario's measurement_type is used");
  if (a.config.empty() && !a.data.empty() && isUtilUwbFolder(a.data)) {
    // A UTIL UWB folder: the shipped settings of its ranging kind, the same for every flight (docs/util_uwb.md).
    a.config = a.source_dir + "/config/" + utilUwbSettingsFile(a.data);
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
  if (!a.gtsam_result.empty() && a.estimator != "gtsam") usageError("--gtsam-result applies to --estimator gtsam only");
  if (a.batch_check && a.estimator != "graph") usageError("--batch-check applies to --estimator graph only");
  return a;
}

}  // namespace pipeline
}  // namespace til
