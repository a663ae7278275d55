/// @file dataset_io.h
/// @brief Readers and writers for the EuRoC ASL layout and TUM trajectories (no ROS).
///
/// Supported inputs (see data/euroc_V1_01_easy/SOURCE.md for the flat layout):
///  - an official EuRoC folder: DIR/mav0/imu0/data.csv and DIR/mav0/state_groundtruth_estimate0/data.csv
///    (or DIR itself being the mav0 folder);
///  - the flat layout: DIR/imu0.csv plus DIR/groundtruth_ns.csv (ASL, ns) or DIR/groundtruth.csv (TUM, seconds).
/// Every reader throws DatasetError naming the file and the 1-based line of a malformed line.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

#include "toa_imu_localization/common/types.h"

namespace til {

/// Error raised by the dataset readers; what() names the file (and line where relevant).
class DatasetError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// True IMU biases at one stamp (synthetic data, or the bias columns of an official ground-truth file).
struct ImuBiasSample {
  double t_s = 0.0;                ///< stamp [s]
  Vec3 gyro_radps = Vec3::Zero();  ///< gyro bias in body [rad/s]
  Vec3 acc_mps2 = Vec3::Zero();    ///< accelerometer bias in body [m/s^2]
};

/// The two trajectory file formats the readers understand.
enum class TrajectoryFormat {
  kEurocAsl,  ///< comma separated, int64 ns stamp, p xyz, q wxyz (extra columns ignored)
  kTum,       ///< blank separated, stamp in s, p xyz, q xyzw
};

/// Where loadDataset() finds the files of a dataset folder.
struct DatasetPaths {
  std::string imu_path;
  std::string groundtruth_path;
  TrajectoryFormat groundtruth_format = TrajectoryFormat::kEurocAsl;
};

/// An IMU + ground-truth recording.
struct Dataset {
  std::string imu_path;           ///< file the IMU came from
  std::string groundtruth_path;   ///< file the ground truth came from
  std::vector<ImuSample> imu;     ///< in file order (not filtered: the estimator rejects bad samples itself)
  Trajectory groundtruth;         ///< in file order
  /// Exact int64 stamps as read (a double holds a 1.4e18 ns EuRoC stamp only to ~240 ns). loadDataset() fills them;
  /// writeEurocFolder() prefers them over t_s when they have one entry per sample. May be left empty.
  std::vector<int64_t> imu_stamps_ns;
  std::vector<int64_t> groundtruth_stamps_ns;
};

/// Read an EuRoC ASL IMU CSV (`#timestamp [ns],w_x,w_y,w_z,a_x,a_y,a_z`, header lines start with '#').
std::vector<ImuSample> readEurocImuCsv(const std::string& path);
/// Read an EuRoC ASL ground-truth CSV (`#timestamp [ns],p_x,p_y,p_z,q_w,q_x,q_y,q_z[,...]`, extra columns ignored).
Trajectory readEurocGroundTruthCsv(const std::string& path);
/// Same, also returning the exact ns stamps (one per sample) when stamps_ns is not null.
std::vector<ImuSample> readEurocImuCsv(const std::string& path, std::vector<int64_t>* stamps_ns);
Trajectory readEurocGroundTruthCsv(const std::string& path, std::vector<int64_t>* stamps_ns);
/// Read a TUM trajectory (`t[s] tx ty tz qx qy qz qw`, space separated, '#' comments).
Trajectory readTum(const std::string& path);
/// Locate and read IMU and ground truth in any supported layout (see the file comment).
Dataset loadDataset(const std::string& dir);
/// Locate the files loadDataset() would read (throws DatasetError naming dir if none is found).
DatasetPaths findDataset(const std::string& dir);
/// Tell TUM from EuRoC ASL by the first data line (commas => ASL). Throws DatasetError if there is no data line.
TrajectoryFormat detectTrajectoryFormat(const std::string& path);
/// Read a trajectory in either format (detectTrajectoryFormat()).
Trajectory readTrajectory(const std::string& path);
/// Ground truth from a dataset folder (any layout loadDataset accepts) or from a trajectory file (TUM or ASL);
/// used_path receives the file read.
Trajectory loadGroundTruth(const std::string& dir_or_file, std::string* used_path = nullptr);
/// Read a bias CSV written by writeImuBiasCsv().
std::vector<ImuBiasSample> readImuBiasCsv(const std::string& path);

/// int64 ns -> s, rounding once (whole seconds are exact in a double).
double nsToSeconds(int64_t ns);
/// s -> nearest int64 ns (inverse of nsToSeconds for every stamp nsToSeconds produced).
int64_t secondsToNs(double t_s);

/// Writers create missing parent folders and throw DatasetError naming the path if it cannot be written. Values are
/// printed as the shortest text that reads back to the same double (always >= 9 significant digits of information).
/// Write an EuRoC ASL IMU CSV with ns stamps (the exact inverse of readEurocImuCsv to the printed precision).
void writeEurocImuCsv(const std::string& path, const std::vector<ImuSample>& imu);
/// Write an EuRoC ASL ground-truth CSV with ns stamps.
void writeEurocGroundTruthCsv(const std::string& path, const Trajectory& traj);
/// Same, with the official file's velocity and bias columns (17 columns); both vectors have one row per pose.
/// stamps_ns as in the overloads below (empty: from t_s).
void writeEurocGroundTruthCsv(const std::string& path, const Trajectory& traj, const std::vector<Vec3>& v_world,
                              const std::vector<ImuBiasSample>& biases, const std::vector<int64_t>& stamps_ns = {});
/// Writers taking stamps_ns print those exact stamps (one per row) instead of secondsToNs(t_s).
void writeEurocImuCsv(const std::string& path, const std::vector<ImuSample>& imu, const std::vector<int64_t>& stamps_ns);
void writeEurocGroundTruthCsv(const std::string& path, const Trajectory& traj, const std::vector<int64_t>& stamps_ns);
/// Write true IMU biases: `#timestamp [ns],b_w_x,b_w_y,b_w_z,b_a_x,b_a_y,b_a_z`.
void writeImuBiasCsv(const std::string& path, const std::vector<ImuBiasSample>& biases,
                     const std::vector<int64_t>& stamps_ns = {});
/// Write a TUM trajectory (seconds with 9 decimals, positions and quaternions with 9 decimals).
void writeTum(const std::string& path, const Trajectory& traj);

/// Write a dataset as an official-style EuRoC folder: DIR/mav0/imu0/data.csv and
/// DIR/mav0/state_groundtruth_estimate0/data.csv (creates the folders).
void writeEurocFolder(const std::string& dir, const Dataset& ds);

}  // namespace til
