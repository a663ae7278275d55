/// @file metrics.h
/// @brief Trajectory association and error metrics (no ROS). Positions in metres, rotations in degrees.
///
/// ATE follows Sturm et al. (TUM RGB-D benchmark, IROS 2012): RMSE of position differences after association;
/// unaligned by default (the reference paper's choice), optionally after a least-squares SE(3) alignment (Umeyama
/// 1991, without scale). RPE over a delta follows the same paper.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "toa_imu_localization/common/types.h"

namespace til {
namespace eval {

/// How estimated poses are paired with ground truth.
enum class Association {
  kNearest,      ///< the temporally closest ground-truth pose within max_dt_s (the paper's choice)
  kInterpolate,  ///< ground truth interpolated at the estimate's stamp (linear position, slerp rotation); both
                 ///< bracketing ground-truth samples must lie within max_dt_s (no extrapolation, no gap bridging)
};

struct AssociationOptions {
  Association method = Association::kNearest;
  double max_dt_s = 0.02;  ///< pairs further apart in time are dropped [s]
};

/// A pair of poses at (nearly) the same time.
struct PosePair {
  double t_s = 0.0;
  StampedPose est;
  StampedPose gt;
};

/// Pair each estimate with ground truth. Both inputs must be sorted by time with no duplicated stamps
/// (throws std::invalid_argument naming which input is not). Throws if no pair can be formed.
std::vector<PosePair> associate(const Trajectory& est, const Trajectory& gt, const AssociationOptions& opt = {});

/// The airborne part [t0, t1] of a flight, from its ground truth alone: the floor level is the median height of
/// the poses in the first floor_window_s; t0 is the stamp of the first pose higher than floor + height_m, t1 that of
/// the last one. nullopt if no pose is that high (a vehicle that never took off).
std::optional<std::pair<double, double>> airborneSpan(const Trajectory& gt, double height_m = 0.1,
                                                      double floor_window_s = 1.0);
/// The poses of traj stamped within [t0, t1].
Trajectory within(const Trajectory& traj, double t0, double t1);

/// Position error statistics.
struct PositionErrors {
  size_t count = 0;
  double ate_rmse_m = 0.0;        ///< sqrt(mean ||p_est - p_gt||^2)
  Vec3 rmse_xyz_m = Vec3::Zero(); ///< per-axis RMSE E_x, E_y, E_z
  double mean_m = 0.0, median_m = 0.0, max_m = 0.0;
  /// Points of the error CDF that 5G positioning reports (3GPP TR 38.857, the evaluation of NR positioning:
  /// horizontal and vertical error at 50 / 80 / 90 %), by nearest rank (eval::nearestRank).
  struct CdfPoints {
    double p50 = 0.0, p80 = 0.0, p90 = 0.0;
  };
  CdfPoints horizontal_m;  ///< of ||(e_x, e_y)||
  CdfPoints vertical_m;    ///< of |e_z|
};

/// Rotation error statistics (rotation error R_gt^T R_est).
struct RotationErrors {
  double rmse_deg = 0.0;
  double rmse_roll_pitch_deg = 0.0;  ///< tilt part: angle between R_est^T e_z and R_gt^T e_z (the world vertical in
                                     ///< each body frame; what gravity observes)
  double rmse_yaw_deg = 0.0;         ///< heading part: twist about the world z axis of E = R_est R_gt^T
  double max_deg = 0.0;
};

/// Relative pose error over a fixed delta (Sturm et al. 2012, the definition evo uses):
/// E_ij = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j) with Q = ground truth and P = estimate (SE(3) poses world <- body);
/// trans = ||translation(E_ij)|| (evo `-r trans_part`), rot = |angle(E_ij)| (evo `-r angle_deg`); RMSE over all
/// pairs (i, j). Invariant to any rigid transform applied to the whole estimate, so alignment does not change it.
/// With no pair (trajectory shorter than the delta) count is 0 and both RMSEs are NaN.
struct RelativeErrors {
  size_t count = 0;
  double rmse_trans_m = 0.0;
  double rmse_rot_deg = 0.0;
};

/// Throws std::invalid_argument on an empty input. Median of an even count is the mean of the two middle values.
PositionErrors positionErrors(const std::vector<PosePair>& pairs);

/// associate(), but no pairs (rather than an exception) when either trajectory is empty or they do not overlap in
/// time (e.g. an estimator that refused every range has its initial state alone).
std::vector<PosePair> associateOrNone(const Trajectory& est, const Trajectory& gt, const AssociationOptions& opt = {});
/// positionErrors of associateOrNone(est, gt, opt); without a pair: count 0, NaN ATE and maximum.
PositionErrors positionErrorsOrNan(const Trajectory& est, const Trajectory& gt, const AssociationOptions& opt = {});
/// Angle = |Log(R_gt^T R_est)|; with E = R_est R_gt^T (world-frame error): tilt = angle between E^T e_z and e_z,
/// yaw = swing-twist twist of E about the world z axis, wrapped to [-180, 180) deg. Both are independent of the
/// body-axis convention (a body mounted x-up, as EuRoC's IMU, gives the same split as a level z-up one).
RotationErrors rotationErrors(const std::vector<PosePair>& pairs);
/// RPE between pair i and pair i + delta_pairs for every i (delta_pairs = 1: consecutive evaluated poses, identical
/// to `evo_rpe -d 1 -u f`; for delta_pairs > 1 all overlapping pairs are used, like evo's --all_pairs).
RelativeErrors relativeErrorsByCount(const std::vector<PosePair>& pairs, int delta_pairs);
/// RPE between pair i and the first pair at least delta_s later.
RelativeErrors relativeErrorsByTime(const std::vector<PosePair>& pairs, double delta_s);
/// Least-squares rigid alignment of estimate onto ground truth (Umeyama, no scale); returns the aligned pairs.
std::vector<PosePair> alignSE3(const std::vector<PosePair>& pairs);

/// A rigid transform gt <- est: p_gt = R_gt_est p_est + t_gt_est.
struct RigidTransform {
  Mat3 R_gt_est = Mat3::Identity();
  Vec3 t_gt_est = Vec3::Zero();
};
/// The transform alignSE3() applies: argmin_{R,t} sum ||p_gt - (R p_est + t)||^2 (Umeyama 1991, scale fixed to 1).
/// Throws std::invalid_argument for fewer than 3 pairs.
RigidTransform umeyamaAlignment(const std::vector<PosePair>& pairs);
/// Apply T to every estimated pose (position and attitude); ground truth is unchanged.
std::vector<PosePair> applyTransform(const std::vector<PosePair>& pairs, const RigidTransform& T);

}  // namespace eval
}  // namespace til
