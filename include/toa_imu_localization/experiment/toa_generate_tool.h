/// @file toa_generate_tool.h
/// @brief scripts/toa_generate as a library: ground truth -> simulated 5G NR TOA ranges (CSV), the per-BS error
///        statistics against the paper's Table II (stdout and FILE.stats.json), one epoch's correlation profile
///        (Fig. 2) and the data of the radio figures. tools/toa_generate.cpp is the command around it.
#pragma once

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace til {
namespace pipeline {

/// The --help text.
extern const char* const kToaGenerateUsage;

struct ToaGenerateArgs {
  bool help = false;  ///< --help / -h: print kToaGenerateUsage, nothing else
  std::string data, scenario, scenario_file, bs_file, out, profile_out = "profile.csv", los_mode, mtype, figures;
  int num_bs = 0, profile_bs = 1;  ///< num_bs 0: all stations of the file
  std::string mode = "paper";
  std::vector<std::uint64_t> seeds{1};
  double snr_db = NAN, dump_t = NAN;
  bool no_multipath = false, snr_set = false;
};

/// Parses the command line (throws ConfigError naming the option).
ToaGenerateArgs parseToaGenerateArgs(int argc, const char* const* argv);

/// Generates the ranges of every seed and writes what a asks for; scenarios by name come from
/// scenario_dir/NAME.yaml. Throws ConfigError / DatasetError on bad input.
void runToaGenerate(const ToaGenerateArgs& a, const std::string& scenario_dir);

}  // namespace pipeline
}  // namespace til
