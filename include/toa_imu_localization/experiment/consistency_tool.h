/// @file consistency_tool.h
/// @brief scripts/consistency as a library: its command line and the Monte-Carlo run over seeds with its report
///        (DIR/consistency.json, consistency.md, nees_over_time.csv). tools/consistency.cpp is the command around it.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "toa_imu_localization/experiment/tool_args.h"

namespace til {
namespace pipeline {

/// The --help text.
extern const char* const kConsistencyUsage;

struct ConsistencyToolArgs {
  bool help = false;  ///< -h / --help: print kConsistencyUsage, nothing else
  int seeds = 20, num_bs = 0, stride = 1;
  double duration = 30.0, sigma = 0.18;
  std::vector<std::pair<std::string, std::string>> sets;  ///< --set KEY=VALUE, in order
  std::string out, bs_file;  ///< bs_file: default_bs_file unless --bs-file
};

/// Parses the command line (throws UsageError).
ConsistencyToolArgs parseConsistencyToolArgs(int argc, const char* const* argv, const std::string& default_bs_file);

/// Runs seeds 1..a.seeds, prints each seed's and the pooled figures and writes the report into a.out. Returns 0, or 1
/// if a seed's run failed (the reason on stderr). Throws UsageError for stations or settings it cannot use.
int runConsistencyTool(const ConsistencyToolArgs& a);

}  // namespace pipeline
}  // namespace til
