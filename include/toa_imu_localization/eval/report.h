/// @file report.h
/// @brief One call that runs association, optional alignment and every metric, and its JSON form (no ROS).
/// evaluationRecord() is the one writer of an evaluation record: scripts/evaluate prints it, offline_run's
/// metrics.json ("evaluation", "evaluation_online"), the experiment's results.json ("smoothed", "online") and the
/// ROS node's run report hold it. Its keys are an interface (see docs/evaluation.md).
#pragma once

#include <string>

#include "toa_imu_localization/io/json_io.h"
#include "toa_imu_localization/eval/metrics.h"

namespace til {
namespace eval {

struct EvaluationOptions {
  AssociationOptions association;
  bool align = false;         ///< Umeyama SE(3) alignment before ATE / rotation errors (RPE is invariant to it)
  double rpe_delta_s = 1.0;   ///< the time delta of the second RPE [s]
};

struct EvaluationReport {
  EvaluationOptions options;
  size_t count = 0;                     ///< associated pairs
  size_t est_poses = 0;                 ///< poses in the estimate
  size_t unmatched = 0;                 ///< estimate poses without ground truth within max_dt (gaps, ends)
  PositionErrors position;
  RotationErrors rotation;
  RelativeErrors rpe_consecutive;       ///< consecutive evaluated poses
  RelativeErrors rpe_delta;             ///< over options.rpe_delta_s
  RigidTransform alignment;             ///< identity unless options.align
};

/// Associate est with gt, align if asked, compute all metrics. Throws std::invalid_argument like associate().
EvaluationReport evaluateTrajectory(const Trajectory& est, const Trajectory& gt, const EvaluationOptions& opt = {});

/// The evaluation record: a JSON object with keys ate_m, rmse_xyz_m [3], mean_m, median_m, max_m,
/// horizontal_error_m and vertical_error_m {p50, p80, p90} (TR 38.857's CDF points), rot_rmse_deg,
/// rot_rmse_roll_pitch_deg, rot_rmse_yaw_deg, rot_max_deg, rpe_consecutive {trans_m, rot_deg, count}, rpe_1s {...}
/// (named after rpe_delta_s: rpe_1s for 1 s, rpe_2.5s for 2.5 s), count, est_poses, unmatched, aligned,
/// association, max_dt_s, in that order. NaN (an RPE without pairs) is null. has_orientation = false (an estimator
/// without attitude, e.g. multilateration) makes every rotation entry null.
Json evaluationRecord(const EvaluationReport& r, bool has_orientation = true);

/// The per-pose errors of est against gt as evaluateTrajectory(est, gt, opt) paired them (aligned with r's
/// transform when opt.align): CSV t_s,err_x_m,err_y_m,err_z_m,err_m,rot_err_deg. Throws DatasetError naming the
/// path if it cannot be written.
void writeErrorCsv(const std::string& path, const Trajectory& est, const Trajectory& gt, const EvaluationOptions& opt,
                   const EvaluationReport& r);

/// evaluationRecord(r) as the text scripts/evaluate prints (indented, final newline).
std::string toJson(const EvaluationReport& r);

}  // namespace eval
}  // namespace til
