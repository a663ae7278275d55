/// @file sweep.h
/// @brief The evaluation sweep as a library (no ROS): a grid of jobs (scenario x BS count x TOA mode x seed), each
///        one run = 5G TOA ranges from the signal layer + the estimator on one loaded flight (runOffline), evaluated
///        against its ground truth; the jobs spread over worker threads. tools/experiment.cpp is its command line,
///        experiment/sweep_report.h writes the results.
#pragma once

#include <cmath>
#include <cstddef>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "toa_imu_localization/io/dataset_io.h"
#include "toa_imu_localization/eval/report.h"
#include "toa_imu_localization/eval/statistics.h"

namespace til {
namespace pipeline {

/// One configuration of the sweep.
struct SweepJob {
  std::string scenario;  ///< config/scenarios/NAME.yaml
  std::string mode;      ///< TOA detection: paper | refined
  int num_bs = 5;        ///< the first K stations of the deployment file
  int seed = 1;
  /// SCENARIO_MODE_Kbs_sSEED
  std::string name() const;
};

/// Every combination, nested as scenarios > BS counts > modes > seeds first_seed..first_seed + seeds - 1.
std::vector<SweepJob> jobGrid(const std::vector<std::string>& scenarios, const std::vector<int>& bs_counts,
                              const std::vector<std::string>& modes, int first_seed, int seeds);

struct SweepOptions {
  std::string scenario_dir;             ///< folder of the scenario YAML files
  std::string bs_file;                  ///< deployment file (common/deployment.h): the base stations
  double duration_s = 0.0;              ///< the first S seconds of the flight; 0 = all
  std::string robust_kernel = "none";   ///< on the range factors: none | huber | cauchy
  double robust_threshold = 3.0;        ///< [sigmas]
  double gate_sigmas = 0.0;             ///< innovation gate (EstimatorParams::range_gate_sigmas); 0: none, as the paper
  /// More estimator settings (EstimatorParams::table() keys, e.g. range_bias_model=random_walk), applied last.
  std::vector<std::pair<std::string, std::string>> estimator_settings;
  /// Range generation one job at a time (FFTW's planner is not thread-safe unless fftw_make_planner_thread_safe()
  /// of libfftw3_threads was called).
  bool serialize_radio = true;
};

/// What one run yields: the evaluation (nearest ground truth within 20 ms, unaligned as the paper; aligned ATE
/// beside it), TOA error and timing statistics, the solver's counters, the associated smoothed poses.
struct SweepRun {
  SweepJob job;
  bool ok = false;
  std::string error;  ///< why the run failed (ok = false)
  eval::EvaluationReport smoothed, online;
  double ate_aligned_smoothed = NAN, ate_aligned_online = NAN;
  std::vector<eval::ToaStats> toa;
  eval::TimingStats timing;
  double refine_ms = 0.0, wall_s = 0.0;
  size_t nodes = 0, range_factors = 0, damped = 0, failed = 0, warnings = 0;
  std::map<std::string, size_t> rejected;
  std::vector<eval::PosePair> pairs;  ///< smoothed, associated with ground truth
};

/// One job; an exception inside becomes ok = false with its message.
SweepRun runSweepJob(const SweepJob& job, const Dataset& data, const SweepOptions& opt);

/// Every job on `threads` workers (at most one per job). Fewest BSs start first: those runs are the slowest (the
/// under-constrained directions keep the smoother relinearising), so this balances the workers. The result is in
/// the order of `jobs`. progress(done, run), if given, is called after each run, one call at a time.
std::vector<SweepRun> runSweep(const std::vector<SweepJob>& jobs, const Dataset& data, const SweepOptions& opt,
                               int threads, const std::function<void(size_t done, const SweepRun& run)>& progress = {});

}  // namespace pipeline
}  // namespace til
