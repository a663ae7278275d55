/// @file run_report.h
/// @brief What a live (ROS) run leaves behind for the evaluation tools, ROS-free: TUM trajectories of the smoothed
///        and online estimates and of the ground truth received, per-update timings and a metrics.json with the
///        same key names as scripts/offline_run (ate_smoothed_m, ate_online_m, rmse_xyz_*_m, timing_ms).
#pragma once

#include <map>
#include <string>
#include <vector>

#include "toa_imu_localization/common/types.h"
#include "toa_imu_localization/input/run_record.h"

namespace til {
namespace pipeline {

struct RunSummary {
  bool has_ate = false;
  double ate_smoothed_m = 0.0, ate_online_m = 0.0;
  bool has_ate_odometry = false;
  double ate_odometry_m = 0.0;
  Vec3 rmse_xyz_smoothed_m = Vec3::Zero(), rmse_xyz_online_m = Vec3::Zero();
  size_t pairs_smoothed = 0, pairs_online = 0;
  double timing_mean_ms = 0, timing_median_ms = 0, timing_p95_ms = 0, timing_max_ms = 0;
};

/// ATE (unaligned, nearest ground truth within 20 ms: the paper's protocol) and timing statistics.
RunSummary summarize(const RunRecord& rec);
/// Writes DIR/smoothed_tum.txt, online_tum.txt, odometry_tum.txt and groundtruth_tum.txt (if any), timing.json,
/// metrics.json (creates DIR; "ate_odometry_m" and "odometry_latency_ms" {p50, p99, max, count} are null without
/// odometry). Throws DatasetError naming the path on a write failure.
RunSummary writeRunReport(const std::string& dir, const RunRecord& rec);

}  // namespace pipeline
}  // namespace til
