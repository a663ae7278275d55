/// @file paper_cell.h
/// @brief One cell of the paper's evaluation (no ROS): a scenario, a TOA detection mode and a seed on one loaded
///        flight, run for several BS counts. The radio layer draws each station's streams from (seed, station id)
///        alone (radio/rng.h), so the ranges of the first K stations do not depend on how many others are
///        simulated: the cell generates them once for the largest count and gives each run its stations' share.
///        Each run = those ranges + the estimator (runOffline), evaluated against the ground truth. The experiment
///        engine (python/til_experiment, suite "paper") spreads cells over processes or a Dask cluster and
///        assembles the sweep; tools/paper_cell.cpp is one cell's command line (experiment/paper_cell_tool.h).
#pragma once

#include <cmath>
#include <cstddef>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "toa_imu_localization/eval/report.h"
#include "toa_imu_localization/eval/statistics.h"
#include "toa_imu_localization/io/dataset_io.h"
#include "toa_imu_localization/io/json_io.h"

namespace til {
namespace pipeline {

/// What a cell runs.
struct PaperCell {
  std::string scenario;            ///< config/scenarios/NAME.yaml
  std::string mode = "paper";      ///< TOA detection: paper | refined
  int seed = 1;
  std::vector<int> bs_counts{2, 3, 4, 5};  ///< each run uses the first K stations of the deployment file
};

struct PaperCellOptions {
  std::string scenario_dir;             ///< folder of the scenario YAML files
  std::string bs_file;                  ///< deployment file (common/deployment.h): the base stations
  double duration_s = 0.0;              ///< the first S seconds of the flight; 0 = all
  std::string robust_kernel = "none";   ///< on the range factors: none | huber | cauchy
  double robust_threshold = 3.0;        ///< [sigmas]
  double gate_sigmas = 0.0;             ///< innovation gate (EstimatorParams::range_gate_sigmas); 0: none, as the paper
  /// More estimator settings (EstimatorParams::table() keys, e.g. range_bias_model=random_walk), applied last.
  std::vector<std::pair<std::string, std::string>> estimator_settings;
};

/// What one run (one BS count) yields: the evaluation (nearest ground truth within 20 ms, unaligned as the paper;
/// aligned ATE beside it), TOA error and timing statistics, the solver's counters, the associated smoothed poses.
struct PaperRun {
  std::string scenario, mode;
  int num_bs = 0, seed = 0;
  bool ok = false;
  std::string error;  ///< why the run failed (ok = false)
  eval::EvaluationReport smoothed, online;
  double ate_aligned_smoothed = NAN, ate_aligned_online = NAN;
  std::vector<eval::ToaStats> toa;
  eval::TimingStats timing;
  double refine_ms = 0.0, wall_s = 0.0;  ///< wall_s of the first run includes generating the cell's ranges
  size_t nodes = 0, range_factors = 0, damped = 0, failed = 0, warnings = 0;
  std::map<std::string, size_t> rejected;
  std::vector<eval::PosePair> pairs;  ///< smoothed, associated with ground truth
};

/// Every BS count of the cell, in its order; an exception inside a run becomes ok = false with its message.
std::vector<PaperRun> runPaperCell(const PaperCell& cell, const Dataset& data, const PaperCellOptions& opt);

/// One record of the sweep's results.json (docs/experiment.md): the run beside the paper's values and targets.
Json paperRunJson(const PaperRun& run);

/// DIR/records.json ({"duration_s": the stretch of flight used, "machine", "paper_timing": the paper's solver
/// timing, "records": the records in run order}), DIR/errors.csv (signed per-axis error of every smoothed node:
/// scenario,mode,num_bs,seed,t_s,err_x_m,err_y_m,err_z_m,err_m) and DIR/trajectories/SCENARIO_MODE_Kbs.csv (estimate
/// and associated ground truth). Throws std::runtime_error naming the file that cannot be written.
void writePaperCell(const std::string& dir, const std::vector<PaperRun>& runs, double duration_s);

}  // namespace pipeline
}  // namespace til
