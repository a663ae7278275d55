/// @file nav_state.h
/// @brief The navigation state every estimator outputs and the IMU piece every estimator integrates (no ROS).
#pragma once

#include <cmath>

#include "toa_imu_localization/common/types.h"

namespace til {

/// A navigation state estimate.
struct NavState {
  double t_s = 0.0;
  Pose3 pose;
  Vec3 v_world = Vec3::Zero();
  Vec6 bias = Vec6::Zero();  ///< [b_g; b_a]
};

/// Every number of x finite: an estimate at all (a diverged filter's NaN is none).
inline bool isFinite(const NavState& x) {
  return std::isfinite(x.t_s) && x.pose.p_body_in_world.allFinite() && x.pose.R_world_body.allFinite() &&
         x.v_world.allFinite() && x.bias.allFinite();
}

/// One IMU sample held constant over dt_s: a piece of the interval between two epochs (the graph integrates the
/// same pieces into its preintegration, the filters propagate over them, the problem dump writes them).
struct ImuPiece {
  double dt_s = 0.0;
  Vec3 gyro = Vec3::Zero(), acc = Vec3::Zero();
  bool gap = false;  ///< held across an IMU gap (longer than max_imu_gap_s): what happened meanwhile is unknown
};

}  // namespace til
