/// @file sweep_report.h
/// @brief The files of an evaluation sweep (experiment/sweep.h) in a results folder (no ROS): results.json (one
///        record per configuration, mode and seed, the paper's value beside ours; docs/experiment.md),
///        results.csv (one line per run), errors.csv (per-node errors of the smoothed trajectories, for box plots)
///        and trajectories/ (the first seed's estimate beside its ground truth).
#pragma once

#include <string>
#include <vector>

#include "toa_imu_localization/io/json_io.h"
#include "toa_imu_localization/common/machine_info.h"
#include "toa_imu_localization/experiment/sweep.h"

namespace til {
namespace pipeline {

/// How the sweep was run: the header of results.json.
struct SweepDescription {
  std::string generated;  ///< UTC time
  std::string data;       ///< the flight's folder
  SweepOptions options;
  double duration_s = 0.0;  ///< of the stretch actually used
  bool quick = false;
  int seeds = 0, first_seed = 1, threads = 1;
  double sweep_wall_s = NAN, sweep_cpu_s = NAN;
  std::string loadavg_start, loadavg_end;
  MachineInfo machine;
  bool has_timing_run = false;
  SweepRun timing_run;  ///< the configuration timed alone on one thread (if has_timing_run)
};

/// One record of results.json.
Json sweepRecordJson(const SweepRun& run);
/// The whole of results.json.
Json sweepResultsJson(const SweepDescription& d, const std::vector<SweepRun>& runs);

/// Writes DIR/results.json, results.csv, errors.csv and trajectories/SCENARIO_MODE_Kbs.csv (runs of the first
/// seed). Throws std::runtime_error naming the file that cannot be written.
void writeSweepResults(const std::string& dir, const SweepDescription& d, const std::vector<SweepRun>& runs);

}  // namespace pipeline
}  // namespace til
