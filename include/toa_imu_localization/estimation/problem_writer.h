/// @file problem_writer.h
/// @brief The estimator's exact problem as files (docs/problem_format.md), for other solvers to solve the same
///        problem (tools/gtsam_isam2.py).
#pragma once

#include <string>

#include "toa_imu_localization/estimation/estimator.h"

namespace til {
namespace pipeline {

/// The "format_version" writeProblem writes (docs/problem_format.md; a problem.json without it is version 1).
constexpr int kProblemFormatVersion = 2;

/// Write the estimator's exact problem (docs/problem_format.md) to dir (created): its parameters, initial state
/// (the prior of node 0), node times, IMU intervals (recordIntervals(true)) and attached ranges of every type,
/// with the range-bias and clock models. A graph the format cannot describe (IMU pieces across a gap) gets
/// dir/NOT_WRITTEN.txt, saying why, instead.
void writeProblem(const std::string& dir, const Estimator& est);

}  // namespace pipeline
}  // namespace til
