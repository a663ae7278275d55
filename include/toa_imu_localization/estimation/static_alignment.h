/// @file static_alignment.h
/// @brief Initial attitude and gyro bias from a window of IMU samples taken at rest (ROS-free).
///
/// At rest the accelerometer measures the specific force f = R^T (0 - g_world) = R^T (0, 0, kGravity), so the
/// mean specific force gives roll and pitch (yaw is unobservable and set to yaw_rad); the mean gyro is the gyro
/// bias. References: Groves, "Principles of GNSS, Inertial, and Multisensor Integrated Navigation Systems", 2nd ed.,
/// section 5.6.2 (levelling), and section 14.2.1 (stationary gyro bias).
#pragma once

#include <string>
#include <vector>

#include "toa_imu_localization/common/types.h"

namespace til {
namespace pipeline {

struct StaticAlignmentResult {
  bool ok = false;
  std::string problem;         ///< why ok is false (too few samples, moving, non-finite)
  Mat3 R_world_body = Mat3::Identity();
  Vec3 gyro_bias_radps = Vec3::Zero();
  Vec3 mean_specific_force_mps2 = Vec3::Zero();  ///< mean accelerometer reading of the window
  double acc_std_mps2 = 0.0;   ///< largest per-axis standard deviation of the specific force in the window
  double gyro_std_radps = 0.0; ///< largest per-axis standard deviation of the angular rate
};

/// Levelling + gyro bias from samples at rest. ok is false if there are fewer than min_samples, the specific force
/// norm is more than 1 m/s^2 from kGravity, or a per-axis std exceeds max_acc_std_mps2 / max_gyro_std_radps.
StaticAlignmentResult alignStatic(const std::vector<ImuSample>& window, double yaw_rad = 0.0, size_t min_samples = 20,
                                  double max_acc_std_mps2 = 0.3, double max_gyro_std_radps = 0.05);

}  // namespace pipeline
}  // namespace til
