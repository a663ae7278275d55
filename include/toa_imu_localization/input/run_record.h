/// @file run_record.h
/// @brief What a run keeps for its report (eval/run_report.h writes it, for the ROS nodes and for offline runs): the
///        final and online trajectories, the ground truth, the IMU-rate odometry, per-update timings and solver
///        statistics, rejections, integrity rows.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "toa_imu_localization/common/types.h"
#include "toa_imu_localization/estimation/integrity.h"

namespace til {
namespace pipeline {

struct RunRecord {
  Trajectory smoothed;                  ///< every node after the final refinement
  Trajectory online;                    ///< newest node right after each update
  Trajectory groundtruth;               ///< body poses received (may be empty)
  Trajectory odometry;                  ///< IMU-rate odometry published (may be empty: filters)
  std::vector<double> odometry_latency_ms;  ///< per odometry message: IMU message receipt to publish [ms]
  std::vector<double> update_ms;        ///< per node update
  /// Per update, the wall time of the estimator's whole step (what the online estimate waits for: with a heading
  /// search, every hypothesis' update; the estimator's epoch assembly): empty where not measured (GTSAM).
  std::vector<double> step_ms;
  std::map<std::string, size_t> rejected;
  std::map<std::string, double> extra;  ///< numbers written under "run": errors, failed; a node's message counts, drops
  std::vector<IntegrityRow> integrity;  ///< after each update (integrity.csv; empty: no verdict)
  size_t reinitialisations = 0;         ///< restarts from the ranges after lost
  std::vector<int> suspect_stations;    ///< stations the integrity monitor named
  std::vector<int> excluded_stations;   ///< stations left out of the estimator at some time (fault exclusion)

  std::string estimator = "graph";      ///< the estimator's name (graph, pf, eskf, multilateration, gtsam)
  bool has_orientation = true;          ///< false: the estimator has no attitude (rotation metrics null)
  size_t num_nodes = 0;                 ///< states estimated
  size_t num_range_factors = 0;         ///< ranges used (a baseline: the ranges given to it)
  std::vector<double> update_groups;    ///< groups re-eliminated per update (the graph; empty otherwise)
  std::vector<double> update_relinearized;  ///< variables relinearised per update (the graph; empty otherwise)
  int refine_iterations = 0;            ///< the final refinement's iterations and time
  double refine_ms = 0.0;
  size_t updates_damped = 0, updates_failed = 0;
  size_t epochs_skipped_gt_gap = 0;     ///< TOA epochs without ranges (a ground-truth gap around them)
  std::map<std::string, double> diagnostics;  ///< the estimator's own numbers (heading search, ...)
  double cpu_s = 0.0;                   ///< CPU time of the run [s] and its peak resident memory [kB]
  long max_rss_kb = 0;
};

}  // namespace pipeline
}  // namespace til
