/// @file run_record.h
/// @brief What a live run keeps for its report (eval/run_report.h writes it): the final and online trajectories,
///        the ground truth received, the IMU-rate odometry, per-update timings, rejections, integrity rows.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "toa_imu_localization/common/types.h"
#include "toa_imu_localization/estimation/integrity.h"

namespace til {
namespace pipeline {

struct RunRecord {
  Trajectory smoothed;                  ///< every node after the final refinement
  Trajectory online;                    ///< newest node right after each update
  Trajectory groundtruth;               ///< body poses received (may be empty)
  Trajectory odometry;                  ///< IMU-rate odometry published (may be empty: filters)
  std::vector<double> odometry_latency_ms;  ///< per odometry message: IMU message receipt to publish [ms]
  std::vector<double> update_ms;        ///< per node update
  std::map<std::string, size_t> rejected;
  std::map<std::string, double> extra;  ///< further numbers written under "run" (message counts, drops, ...)
  std::vector<IntegrityRow> integrity;  ///< after each update (integrity.csv; empty: no verdict)
  size_t reinitialisations = 0;         ///< restarts from the ranges after lost
  std::vector<int> suspect_stations;    ///< stations the integrity monitor named
  std::vector<int> excluded_stations;   ///< stations left out of the estimator at some time (fault exclusion)
};

}  // namespace pipeline
}  // namespace til
