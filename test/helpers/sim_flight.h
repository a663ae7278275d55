// A small analytic flight for backend tests (independent of the synthetic-data generator): smooth position and
// attitude functions of time, IMU from their derivatives, ranges from the true positions.
#pragma once

#include <random>
#include <vector>

#include "toa_imu_localization/common/types.h"

namespace til {
namespace testing {

struct SimFlight {
  std::vector<ImuSample> imu;   // 200 Hz
  Trajectory truth;             // at the IMU stamps
  std::vector<Vec3> velocity;   // world, at the IMU stamps
};

/// Pose of the analytic flight at time t (position within a 6 x 6 x 2 m box, attitude swinging smoothly).
Pose3 simPose(double t);
Vec3 simVelocity(double t);

/// Simulate duration_s of flight at 200 Hz; IMU white noise at the EuRoC densities times noise_scale (0: none),
/// constant biases b_g, b_a added to the measurements.
SimFlight simulateFlight(double duration_s, double noise_scale, const Vec3& b_g, const Vec3& b_a, std::uint64_t seed);

/// Ranges every 1/rate_hz s (from t = 0) to the given stations: true distance + N(0, sigma^2).
std::vector<RangeMeasurement> simulateRanges(double duration_s, double rate_hz, const std::vector<BaseStation>& bss,
                                             double sigma_m, std::uint64_t seed);

}  // namespace testing
}  // namespace til
