/// @file types.h
/// @brief Plain value types shared by every core library (no ROS). Units: SI; frames named in the field names.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

namespace til {

using Vec3 = Eigen::Vector3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Vec9 = Eigen::Matrix<double, 9, 1>;
using Mat3 = Eigen::Matrix3d;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Mat9 = Eigen::Matrix<double, 9, 9>;
using Quat = Eigen::Quaterniond;
using VecX = Eigen::VectorXd;
using MatX = Eigen::MatrixXd;

/// One IMU sample in the body (= IMU) frame.
struct ImuSample {
  double t_s = 0.0;            ///< stamp [s]
  Vec3 gyro_radps = Vec3::Zero();  ///< angular rate of body w.r.t. world, in body [rad/s]
  Vec3 acc_mps2 = Vec3::Zero();    ///< specific force in body [m/s^2]
};

/// A rigid pose world <- body: p_world = R_world_body * p_body + p_body_in_world.
struct Pose3 {
  Mat3 R_world_body = Mat3::Identity();
  Vec3 p_body_in_world = Vec3::Zero();
};

/// A time-stamped pose of the body in the world (map) frame.
struct StampedPose {
  double t_s = 0.0;
  Quat q_world_body = Quat::Identity();  ///< Hamilton, rotates body vectors into the world frame
  Vec3 p_body_in_world = Vec3::Zero();
};
using Trajectory = std::vector<StampedPose>;

/// Receiver antenna state at one range epoch (what the radio layer generates ranges from).
struct ReceiverState {
  double t_s = 0.0;
  Vec3 p_rx_in_world = Vec3::Zero();  ///< antenna position [m]
  Vec3 v_rx_in_world = Vec3::Zero();  ///< antenna velocity [m/s] (differenced ground truth)
};

/// A base station (radio anchor) in the world frame.
struct BaseStation {
  int id = 0;                        ///< id from the deployment file (>= 1; the paper's BS1..BS5 are 1..5)
  Vec3 p_in_world = Vec3::Zero();    ///< antenna position [m]
};

/// What a range-type measurement measures (d_i = || antenna - BS_i ||, c = speed of light):
/// - kToa: d_bs, with ideal clocks (the paper's TOA, and UWB two-way ranging as reported by the tag);
/// - kPseudorange: d_bs + c * (receiver clock offset - BS clock offset), the TOA of an unsynchronised receiver;
/// - kTdoa: d_bs - d_ref (DL-TDOA / RSTD against the reference BS ref_bs_id; the receiver clock cancels; the
///   UTIL convention tdoa_AB = d_B - d_A has bs_id = B, ref_bs_id = A);
/// - kRtt: d_bs from a round trip (multi-RTT): no receiver clock, BS timing error counted twice, halved.
enum class MeasurementType { kToa = 0, kPseudorange = 1, kTdoa = 2, kRtt = 3 };

/// "toa", "pseudorange", "tdoa", "rtt".
const char* measurementTypeName(MeasurementType t);
/// The inverse of measurementTypeName; false for an unknown name.
bool parseMeasurementType(const std::string& name, MeasurementType* out);
/// A set of measurement types as a bit mask (bit int(t)).
using MeasurementTypeSet = unsigned;
constexpr MeasurementTypeSet measurementTypeBit(MeasurementType t) { return 1u << unsigned(t); }
/// What an estimator that models neither clocks nor range differences accepts: ranges of d (TOA and RTT).
constexpr MeasurementTypeSet kRangeTypes =
    measurementTypeBit(MeasurementType::kToa) | measurementTypeBit(MeasurementType::kRtt);
/// "toa, rtt" (the names of the set, in enum order).
std::string measurementTypeNames(MeasurementTypeSet set);

/// The true line-of-sight state of a measurement's link(s), where the source knows it: the 5G signal layer
/// (radio::ToaGenerator) sets kLos / kNlos; recorded data (UTIL UWB) and the Gaussian source leave kUnknown.
/// A TDOA is kNlos if either of its two links is NLOS. Only evaluation reads it (docs/measurement_models.md,
/// "NLOS detection"); no estimator uses it.
enum class LosTruth : std::int8_t { kUnknown = -1, kNlos = 0, kLos = 1 };

/// One range measurement to a base station.
struct RangeMeasurement {
  double t_s = 0.0;           ///< epoch time [s]
  int bs_id = 0;              ///< base station id
  MeasurementType type = MeasurementType::kToa;  ///< what range_m measures (see MeasurementType)
  int ref_bs_id = 0;          ///< reference BS of a kTdoa measurement (0 for the other types)
  double range_m = 0.0;       ///< measured range, or range difference for kTdoa [m]
  double sigma_m = 0.0;       ///< 1-sigma of the range [m]
  double true_range_m = 0.0;  ///< true distance (NaN if unknown) [m]
  bool detected = true;       ///< false if the detector found no peak (range_m is then NaN)
  double quality = 1.0;       ///< detection quality: peak / threshold [-]
  LosTruth los_truth = LosTruth::kUnknown;  ///< true LOS state of the link (evaluation only; see LosTruth)
};

/// A downward range to the floor (a laser time-of-flight ranger along the body's -z axis, e.g. UTIL's tof.csv).
struct HeightMeasurement {
  double t_s = 0.0;
  double range_m = 0.0;  ///< [m]
  double sigma_m = 0.0;  ///< 1-sigma [m]
};

/// Continuous-time IMU noise densities (Kalibr / EuRoC sensor.yaml convention); defaults: EuRoC's ADIS16448
/// (imu0/sensor.yaml). Discrete white-noise std = density / sqrt(dt); bias random-walk step std = walk * sqrt(dt).
struct ImuNoiseDensities {
  double gyro_noise_density = 1.6968e-4;  ///< [rad/s/sqrt(Hz)]
  double acc_noise_density = 2.0e-3;      ///< [m/s^2/sqrt(Hz)]
  double gyro_random_walk = 1.9393e-5;    ///< [rad/s^2/sqrt(Hz)]
  double acc_random_walk = 3.0e-3;        ///< [m/s^3/sqrt(Hz)]
};

/// Standard gravity used throughout [m/s^2]; the world frame has z up, so g_world = (0, 0, -kGravity).
constexpr double kGravity = 9.81;
/// Speed of light in vacuum [m/s].
constexpr double kSpeedOfLight = 299792458.0;

}  // namespace til
