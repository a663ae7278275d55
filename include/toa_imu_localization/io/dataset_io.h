/// @file dataset_io.h
/// @brief Readers and writers for the EuRoC ASL layout and TUM trajectories (no ROS).
///
/// Supported inputs (see data/euroc_V1_01_easy/SOURCE.md for the flat layout):
///  - an official EuRoC folder: DIR/mav0/imu0/data.csv and DIR/mav0/state_groundtruth_estimate0/data.csv
///    (or DIR itself being the mav0 folder);
///  - the flat layout: DIR/imu0.csv plus DIR/groundtruth_ns.csv (ASL, ns) or DIR/groundtruth.csv (TUM, seconds);
///  - a UTIL UWB folder (docs/util_uwb.md): DIR/imu.csv, DIR/gt_pose.csv, DIR/anchors.csv and DIR/twr.csv and/or
///    DIR/tdoa.csv (loadUtilUwb() reads the anchors and ranges as well).
/// Every reader throws DatasetError naming the file and the 1-based line of a malformed line.
#pragma once

#include <functional>
#include <istream>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "toa_imu_localization/common/deployment.h"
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

/// The folder layouts findDataset() recognises.
enum class DatasetLayout {
  kEuroc,    ///< official mav0/ or the flat imu0.csv + groundtruth layout
  kUtilUwb,  ///< UTIL UWB: imu.csv, gt_pose.csv, anchors.csv, twr.csv / tdoa.csv
};

/// Where loadDataset() finds the files of a dataset folder.
struct DatasetPaths {
  std::string imu_path;
  std::string groundtruth_path;
  TrajectoryFormat groundtruth_format = TrajectoryFormat::kEurocAsl;
  DatasetLayout layout = DatasetLayout::kEuroc;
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
  /// Other onboard sensors, in time order (empty when the recording has none): downward ranges to the floor
  /// (UTIL tof.csv).
  std::vector<HeightMeasurement> heights;
  std::string heights_path;       ///< file the heights came from (empty: none)
};

/// Text for a reader: a stream and the name its errors give it (a file's path, or what an in-memory text stands
/// for). Every file reader below opens its file and reads it through its TextInput overload, so that text in memory
/// (the fuzz harnesses, a message) is read by the same code.
struct TextInput {
  std::istream& in;
  std::string name;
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

/// The readers above on a TextInput.
std::vector<ImuSample> readEurocImuCsv(TextInput in, std::vector<int64_t>* stamps_ns = nullptr);
Trajectory readEurocGroundTruthCsv(TextInput in, std::vector<int64_t>* stamps_ns = nullptr);
Trajectory readTum(TextInput in);
TrajectoryFormat detectTrajectoryFormat(TextInput in);
Trajectory readTrajectory(TextInput in);
std::vector<ImuBiasSample> readImuBiasCsv(TextInput in);

// ------------------------------------------------------------------------------------------------ UTIL UWB
// The layout of the UTIL dataset's CSV folders (docs/util_uwb.md; W. Zhao et al., "UTIL: An Ultra-wideband
// Time-difference-of-arrival Indoor Localization Dataset", IJRR 2024): one header line, comma separated, t_s in
// seconds on the vehicle's clock.
//  imu.csv      t_s, acc_x/y/z [m/s^2], gyro_x/y/z [rad/s] (body frame, specific force)
//  gt_pose.csv  t_s, x, y, z [m], qx, qy, qz, qw (body in the Vicon frame, z up)
//  anchors.csv  anchor_id, x, y, z [m], qw, qx, qy, qz (orientation ignored)
//  twr.csv      t_s, anchor_id, range_m
//  tdoa.csv     t_s, idA, idB, tdoa_m with tdoa = d_B - d_A
//  tof.csv      t_s, zrange_m (downward laser range; optional): rows with a negative, non-finite or absent range
//               are dropped and counted (skipped["tof_invalid"], warnings naming file and line)

/// Station id of UTIL anchor a: a + 1. The anchors are numbered from 0, the project's station ids from 1 (a
/// RangeMeasurement's ref_bs_id 0 means "no reference station"), so anchor 0 is station 1, ..., anchor 7 station 8.
constexpr int kUtilStationIdOffset = 1;
inline int utilStationId(int anchor_id) { return anchor_id + kUtilStationIdOffset; }
inline int utilAnchorId(int station_id) { return station_id - kUtilStationIdOffset; }

struct UtilUwbOptions {
  /// Subtracted from every ground-truth stamp: the Vicon pose reaches the vehicle's log about 4 ms after the IMU
  /// sample of the same instant (the dataset's SOURCE.md) [s].
  double groundtruth_latency_s = 0.004;
  double range_sigma_m = 0.1;  ///< sigma_m given to every two-way range and TDOA (the files carry none) [m]
  /// sigma_m of every downward range of tof.csv: about 2 cm, the ranging accuracy of the VL53L1x class of
  /// laser rangers on such decks [m]
  double tof_sigma_m = 0.02;
};

/// A UTIL UWB folder: IMU and ground truth (as loadDataset() gives them), the anchors as a deployment and the
/// ranges. Rows naming an anchor that anchors.csv lacks are dropped and counted (skipped, warnings); every other
/// problem (missing file, malformed line, a stamp earlier than the previous one, a duplicate anchor) is a
/// DatasetError naming the file and line.
struct UtilUwbDataset {
  Dataset data;                       ///< imu + ground truth (stamps minus groundtruth_latency_s; empty without gt_pose.csv)
  std::string anchors_path, twr_path, tdoa_path;  ///< files read (twr / tdoa empty when absent)
  std::vector<StationConfig> anchors; ///< id = utilStationId(anchor_id), prs_id = id, comb_offset 0; by id
  std::vector<RangeMeasurement> twr;  ///< kToa, bs_id = utilStationId(anchor_id), in file order
  std::vector<RangeMeasurement> tdoa; ///< kTdoa, bs_id = utilStationId(idB), ref_bs_id = utilStationId(idA)
  std::map<std::string, size_t> skipped;  ///< rows dropped, by reason ("twr_unknown_anchor", "tdoa_unknown_anchor")
  std::vector<std::string> warnings;      ///< the first few dropped rows, each naming file and line
};

/// True if dir holds imu.csv, anchors.csv and twr.csv, tdoa.csv or gt_pose.csv (the UTIL layout; gt_pose.csv is
/// optional, for evaluation).
bool isUtilUwbFolder(const std::string& dir);
/// The shipped settings of a UTIL folder's ranging kind, a file name under config/: util_uwb.yaml with twr.csv
/// (loadUtilUwb uses the two-way ranges when there are both), else util_uwb_tdoa.yaml.
std::string utilUwbSettingsFile(const std::string& dir);
/// Read a UTIL UWB folder (see UtilUwbDataset). At least one of twr.csv and tdoa.csv must exist.
UtilUwbDataset loadUtilUwb(const std::string& dir, const UtilUwbOptions& opt = {});
/// Read a UTIL anchors.csv (ids mapped with utilStationId).
std::vector<StationConfig> readUtilAnchorsCsv(const std::string& path);
std::vector<StationConfig> readUtilAnchorsCsv(TextInput in);
/// Opens one file of a folder by its name (e.g. "imu.csv"); nullptr if the folder has no such file.
using TextOpener = std::function<std::unique_ptr<std::istream>(const std::string& file_name)>;
/// loadUtilUwb on the files open gives (dir: the folder's name in errors and in the paths of UtilUwbDataset).
UtilUwbDataset readUtilUwb(const TextOpener& open, const std::string& dir, const UtilUwbOptions& opt = {});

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
