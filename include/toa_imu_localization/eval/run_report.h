/// @file run_report.h
/// @brief The one writer of a run's outputs, for the ROS nodes and for scripts/offline_run alike, ROS-free: TUM
///        trajectories of the smoothed, online and IMU-rate estimates, timing.json, integrity.csv and metrics.json
///        (the keys of docs/evaluation.md; test_output_keys pins them).
#pragma once

#include <map>
#include <string>
#include <vector>

#include "toa_imu_localization/common/types.h"
#include "toa_imu_localization/eval/metrics.h"
#include "toa_imu_localization/input/run_record.h"
#include "toa_imu_localization/io/json_io.h"

namespace til {
namespace pipeline {

struct RunSummary {
  bool has_ate = false;
  double ate_smoothed_m = 0.0, ate_online_m = 0.0;
  bool has_ate_odometry = false;
  double ate_odometry_m = 0.0;
  Vec3 rmse_xyz_smoothed_m = Vec3::Zero(), rmse_xyz_online_m = Vec3::Zero();
  size_t pairs_smoothed = 0, pairs_online = 0;
  double timing_mean_ms = 0, timing_median_ms = 0, timing_p95_ms = 0, timing_max_ms = 0, timing_total_s = 0;
};

/// How a run is evaluated and what else its metrics.json says.
struct ReportOptions {
  /// Pairs of estimate and ground truth (rec.groundtruth): nearest pose within 20 ms by default (the paper's
  /// protocol); a UTIL UWB flight interpolates.
  eval::AssociationOptions association;
  /// Further keys of metrics.json, written as given (what the run was: data, deployment, faults, the ROS node's
  /// message counts, ...); a key here replaces the writer's own of the same name.
  Json extra = Json::object();
  bool write_groundtruth = false;  ///< also DIR/groundtruth_tum.txt (the ROS nodes: the poses they received)
};

/// ATE (unaligned) of the smoothed, online and odometry trajectories against rec.groundtruth, and the update-time
/// statistics (eval::timingStats; zeros without updates).
RunSummary summarize(const RunRecord& rec, const eval::AssociationOptions& association = {});

/// metrics.json "integrity": the verdict's summary (null without integrity rows) and, with ground truth, how it held
/// against it: the share of the ground truth's span in ok, and the online poses more than 1 m off that no non-ok
/// state preceded within 2 s.
Json integrityJson(const RunRecord& rec, const eval::AssociationOptions& association = {});

/// The run's metrics.json content (what writeRunReport writes).
Json metricsJson(const RunRecord& rec, const ReportOptions& opt = {});

/// Writes DIR/smoothed_tum.txt, online_tum.txt, odometry_tum.txt (with odometry), integrity.csv (with integrity
/// rows), groundtruth_tum.txt (opt.write_groundtruth), timing.json and metrics.json; creates DIR. Throws
/// DatasetError naming the path on a write failure.
RunSummary writeRunReport(const std::string& dir, const RunRecord& rec, const ReportOptions& opt = {});

/// "odometry_latency_ms" of a live run: nearest-rank p50, p99, the maximum and the count (null without samples).
Json latencyJson(const std::vector<double>& latency_ms);

}  // namespace pipeline
}  // namespace til
