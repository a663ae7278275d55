/// @file offline_tool.h
/// @brief scripts/offline_run as a library: its command line (with --config), and one run from it to the files of
///        --out and an exit code. tools/offline_run.cpp is the command around it.
#pragma once

#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "toa_imu_localization/eval/metrics.h"
#include "toa_imu_localization/experiment/offline_run.h"
#include "toa_imu_localization/experiment/tool_args.h"
#include "toa_imu_localization/input/run_record.h"
#include "toa_imu_localization/sim/faults.h"

namespace til {
namespace pipeline {

/// The --help text.
extern const char* const kOfflineRunUsage;

struct OfflineToolArgs {
  bool help = false;  ///< -h / --help: print kOfflineRunUsage, nothing else
  std::string source_dir;  ///< the source tree: config/ (settings of a UTIL folder, scenarios, stations) and tools/
  std::string data, out, scenario, mode = "paper";
  std::string bs_file;       ///< default: source_dir/config/base_stations.yaml
  std::string true_bs_file;  ///< empty: ranges from bs_file's positions
  bool bs_file_given = false, sigma_given = false;
  std::string config;
  double gt_latency_s = 0.004;     ///< UTIL: the ground truth's lag behind the IMU (UtilUwbOptions)
  double airborne_height_m = 0.1;  ///< UTIL: airborne above floor + this (eval::airborneSpan)
  int num_bs = 0;                  ///< 0: all stations of bs_file
  std::vector<int> bs_ids;         ///< --bs-ids: these stations of bs_file, in this order (not with --num-bs)
  double sigma = 0.18;
  std::string mtype;  ///< --measurement-type (Gaussian ranges)
  double rx_clock_offset_m = 300.0, rx_clock_drift_mps = 0.03;
  unsigned long long seed = 1;
  double duration = 0.0;
  double imu_noise_scale = 1.0;
  double relin = 0.1;
  double integration_sigma = 1e-4;
  bool batch_check = false, quiet = false;
  std::string estimator = "graph";
  /// --gtsam-result DIR: with --estimator gtsam, report GTSAM iSAM2's estimate in DIR (tools/gtsam_isam2.py's
  /// outputs) for the problem the graph's run of the same command dumped into --out; without it, --estimator gtsam
  /// runs that graph (scripts/offline_run takes the three steps).
  std::string gtsam_result;
  std::map<std::string, std::string> settings;         ///< --set
  std::map<std::string, std::string> config_settings;  ///< from --config, the keys --set does not give
  FaultSpec faults;
};

/// Parses the command line and reads --config (throws UsageError).
OfflineToolArgs parseOfflineToolArgs(int argc, const char* const* argv, const std::string& source_dir);

/// Runs the flight a describes and writes the files of --help into a.out. Returns 0 for a result, 1 for a run that
/// gave none (the reason on stderr: no estimate from the data, diverged, lost at the end, never trusted). Throws
/// UsageError for a setting the estimator does not take, other exceptions for data or files it cannot use.
int runOfflineTool(OfflineToolArgs a);

/// The graph's run as a record (eval/run_report.h's input; without the process' CPU time and memory).
RunRecord graphRecord(const OfflineResult& res);

/// Why a finished run is no result, "" when it is one: the estimator failed during it (even if a restart carried
/// it to the end; r.extra "errors" / "failed"), its estimate was lost at the end or never trusted (r.integrity),
/// it gave no estimate from the data, or it diverged (a position error over 1000 m, or none finite, against gt).
/// Without gt only the first three are judged. The rule of runOfflineTool's exit code, and of each paper_cell run.
std::string noResultReason(const RunRecord& r, const Trajectory& gt, const eval::AssociationOptions& ao);

}  // namespace pipeline
}  // namespace til
