/// @file paper_cell_tool.h
/// @brief The command line of one paper cell (experiment/paper_cell.h), the unit of work the experiment engine
///        (python/til_experiment, suite "paper") runs in a process of its pool or on a Dask worker.
#pragma once

#include <string>

#include "toa_imu_localization/experiment/paper_cell.h"
#include "toa_imu_localization/experiment/tool_args.h"

namespace til {
namespace pipeline {

extern const char* const kPaperCellUsage;

struct PaperCellToolArgs {
  bool help = false;
  std::string out, data;
  PaperCell cell;
  PaperCellOptions options;
};

/// Throws UsageError for a command line that cannot run (unknown option, bad value, missing --out / --scenario).
PaperCellToolArgs parsePaperCellToolArgs(int argc, char** argv, const std::string& default_data,
                                         const std::string& default_bs_file, const std::string& default_scenario_dir);

/// Loads the flight, runs the cell, writes its files into args.out. Returns 0 when every run succeeded, 3 when some
/// failed (their records say why); throws std::runtime_error when the cell cannot run or its files not be written.
int runPaperCellTool(const PaperCellToolArgs& args);

}  // namespace pipeline
}  // namespace til
