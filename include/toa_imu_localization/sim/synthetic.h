/// @file synthetic.h
/// @brief A seeded, smooth, EuRoC-like multirotor flight with an analytically exact IMU (no ROS).
///
/// Position: per axis a centre plus three sinusoids (a Lissajous-like curve with random, incommensurate
/// frequencies), bounded by construction inside an 8 x 8 x 3 m room (x, y in [-3.5, 3.5] m, z in [0.5, 2.5] m).
/// Attitude: the body z axis is aligned with the thrust direction f = a_world - g_world (a multirotor can only
/// push along its z axis); the heading (ZYX yaw, exactly) is a separate sum of sinusoids; body x stays in the
/// vertical plane of the heading.
/// IMU (body = IMU frame): gyro = body angular rate w_body = vee(R^T dR/dt); accel = R^T (a_world - g_world) with
/// g_world = (0, 0, -kGravity). Both come from closed-form derivatives (up to jerk) of the sinusoids, so the IMU
/// is consistent with the ground truth to rounding error. Optional ADIS16448-like white noise (discrete std =
/// density / sqrt(dt)) and bias random walk (step std = random_walk * sqrt(dt)), as in the Kalibr IMU noise model
/// (github.com/ethz-asl/kalibr/wiki/IMU-Noise-Model). See docs/synthetic.md.
#pragma once

#include <array>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "toa_imu_localization/io/dataset_io.h"
#include "toa_imu_localization/common/types.h"

namespace til {
namespace synthetic {

/// The flight's IMU noise densities (EuRoC ADIS16448 defaults).
using ImuNoiseParams = ImuNoiseDensities;

struct FlightOptions {
  double duration_s = 90.0;           ///< flight length [s]; the last sample is at <= duration_s
  double rate_hz = 200.0;             ///< IMU and ground-truth rate [Hz] (1e9 / rate_hz must be whole ns)
  int64_t start_ns = 1000000000;      ///< stamp of the first sample [ns] (1 s: avoids ROS's invalid time 0)
  uint64_t seed = 1;                  ///< selects the flight shape and every noise stream
  bool white_noise = true;            ///< add white measurement noise
  bool bias_random_walk = true;       ///< let the biases random-walk
  Vec3 gyro_bias0_radps{-0.0022, 0.0215, 0.0770};  ///< initial gyro bias [rad/s] (V1_01 vicon2gt, first row)
  Vec3 acc_bias0_mps2{-0.0180, 0.0660, 0.0310};    ///< initial accel bias [m/s^2] (V1_01 vicon2gt, first row)
  ImuNoiseParams noise;
  /// A perfect IMU: no white noise, no random walk, zero biases.
  static FlightOptions noiseFree() {
    FlightOptions o;
    o.white_noise = false;
    o.bias_random_walk = false;
    o.gyro_bias0_radps.setZero();
    o.acc_bias0_mps2.setZero();
    return o;
  }
};

/// Exact kinematic state of the flight at one time.
struct FlightState {
  Vec3 p_world = Vec3::Zero();           ///< position [m]
  Vec3 v_world = Vec3::Zero();           ///< velocity [m/s]
  Vec3 a_world = Vec3::Zero();           ///< acceleration [m/s^2]
  Mat3 R_world_body = Mat3::Identity();  ///< attitude
  Vec3 w_body_radps = Vec3::Zero();      ///< angular rate of body w.r.t. world, in body [rad/s]
  Vec3 f_body_mps2 = Vec3::Zero();       ///< specific force R^T (a - g) in body [m/s^2]
  double yaw_rad = 0.0;                  ///< heading (ZYX yaw) [rad]
};

/// The noise-free flight as a function of time (t relative to the first sample, seconds).
class FlightTrajectory {
 public:
  explicit FlightTrajectory(uint64_t seed);
  FlightState evaluate(double t_s) const;

  /// Bounds the flight never leaves (by construction: centre +/- sum of amplitudes) [m].
  Vec3 minCorner() const;
  Vec3 maxCorner() const;

 private:
  struct Sine {
    double amp = 0.0, omega = 0.0, phase = 0.0;  ///< amp * sin(omega t + phase)
  };
  Vec3 centre_ = Vec3::Zero();
  std::array<std::array<Sine, 3>, 3> pos_{};  ///< [axis][term]
  std::array<Sine, 3> yaw_{};
  double yaw0_ = 0.0;
};

/// A generated flight: IMU + ground truth at the same stamps, plus the true velocity and biases at each stamp.
struct SyntheticFlight {
  FlightOptions options;
  Dataset dataset;                    ///< imu[k] and groundtruth[k] share stamp k
  std::vector<Vec3> v_world;          ///< true velocity at each stamp [m/s]
  std::vector<ImuBiasSample> biases;  ///< true biases at each stamp (the ones added to imu[k])
};

/// One stamp of the flight: the IMU sample, the true state, and the biases the sample carries.
struct FlightSample {
  int64_t stamp_ns = 0;
  ImuSample imu;
  FlightState truth;
  ImuBiasSample bias;
};

/// The flight generated one sample at a time, in constant memory (a day-long flight for the benchmarks): the same
/// samples as generateFlight, bit for bit. Throws std::invalid_argument on bad options.
class FlightStream {
 public:
  explicit FlightStream(const FlightOptions& opt);
  /// The next sample; false after the last one (at <= duration_s).
  bool next(FlightSample* out);
  const FlightTrajectory& trajectory() const { return traj_; }
  /// Stamp of the first sample [s].
  double startS() const;
  size_t numSamples() const { return size_t(n_); }

 private:
  FlightOptions opt_;
  FlightTrajectory traj_;
  int64_t period_ns_ = 0, n_ = 0, k_ = 0;
  std::mt19937_64 rng_gw_, rng_aw_, rng_gb_, rng_ab_;
  double sd_gw_ = 0, sd_aw_ = 0, sd_gb_ = 0, sd_ab_ = 0;
  Vec3 bg_, ba_;
};

/// Generate the flight (deterministic for given options: same seed, same output bit for bit).
SyntheticFlight generateFlight(const FlightOptions& opt);

/// Write DIR/mav0/imu0/data.csv, DIR/mav0/imu0/sensor.yaml, DIR/mav0/imu0/true_biases.csv,
/// DIR/mav0/state_groundtruth_estimate0/data.csv (17 official columns: pose, velocity, biases),
/// DIR/groundtruth_tum.txt (TUM copy of the ground truth) and DIR/synthetic.yaml (the options used).
void writeFlight(const std::string& dir, const SyntheticFlight& flight);

}  // namespace synthetic
}  // namespace til
