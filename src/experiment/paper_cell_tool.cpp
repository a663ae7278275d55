/// @file paper_cell_tool.cpp
/// @brief paper_cell's command line and its steps.
#include "toa_imu_localization/experiment/paper_cell_tool.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "toa_imu_localization/common/deployment.h"
#include "toa_imu_localization/estimation/estimator.h"
#include "toa_imu_localization/eval/paper_reference.h"

namespace til {
namespace pipeline {

const char* const kPaperCellUsage = R"(Usage: paper_cell --scenario NAME --mode paper|refined --seed N --out DIR [options]
One cell of the paper's evaluation: 5G TOA ranges of one scenario, detection mode and seed, generated once for the
largest BS count, then the estimator for each BS count on its stations' ranges, evaluated against the flight's ground
truth (nearest pose within 20 ms, unaligned, as the paper). scripts/experiment runs the cells and assembles them.
Writes DIR/records.json, DIR/errors.csv, DIR/trajectories/SCENARIO_MODE_Kbs.csv.
  --out DIR            the cell's folder (created)
  --data DIR           EuRoC folder [data/euroc_V1_01_easy]
  --scenario NAME      quadriga_industrial_los | 3gpp_38901_indoor_los | mmmagic_indoor_los
  --mode paper|refined TOA detection mode [paper]
  --seed N             run seed [1]
  --bs 2,3,4,5         BS counts: the first K stations of --bs-file [2,3,4,5]
  --bs-file FILE       deployment file: the base stations [config/base_stations.yaml]
  --duration S         use the first S seconds of the flight [all]
  --scenario-dir DIR   folder of the scenario YAML files [config/scenarios]
  --gate SIGMAS        innovation gate on the ranges [0: none, as the paper]
  --robust-kernel K    none | huber | cauchy on the range factors [none, as the paper]
  --robust-threshold T the kernel's threshold in sigmas [3]
  --set KEY=VALUE      an estimator setting (EstimatorParams keys; repeatable)
  -h, --help           this text
Exit codes: 0 every run succeeded, 3 some runs failed (records.json says why), 1 error, 2 usage error.
)";

PaperCellToolArgs parsePaperCellToolArgs(int argc, char** argv, const std::string& default_data,
                                         const std::string& default_bs_file, const std::string& default_scenario_dir) {
  PaperCellToolArgs a;
  a.data = default_data;
  a.options.bs_file = default_bs_file;
  a.options.scenario_dir = default_scenario_dir;
  for (int i = 1; i < argc; ++i) {
    const std::string f = argv[i];
    const auto val = [&]() -> std::string {
      if (i + 1 >= argc) throw UsageError(f + " needs a value");
      return argv[++i];
    };
    if (f == "-h" || f == "--help") {
      a.help = true;
      return a;
    } else if (f == "--out") a.out = val();
    else if (f == "--data") a.data = val();
    else if (f == "--scenario") {
      a.cell.scenario = val();
      if (eval::paper::scenarioLabel(a.cell.scenario) == a.cell.scenario)
        throw UsageError("--scenario: unknown scenario '" + a.cell.scenario + "'");
    } else if (f == "--mode") {
      a.cell.mode = val();
      if (a.cell.mode != "paper" && a.cell.mode != "refined")
        throw UsageError("--mode: expected paper or refined, got '" + a.cell.mode + "'");
    } else if (f == "--seed") a.cell.seed = int(integerArg(f, val(), 0, 1000000));
    else if (f == "--bs") {
      a.cell.bs_counts.clear();
      std::stringstream ss(val());
      std::string item;
      while (std::getline(ss, item, ','))
        if (!item.empty()) a.cell.bs_counts.push_back(int(integerArg("--bs", item, 1, 64)));
      if (a.cell.bs_counts.empty()) throw UsageError("--bs: no BS count");
    } else if (f == "--bs-file") a.options.bs_file = val();
    else if (f == "--duration") {
      a.options.duration_s = numberArg(f, val());
      if (!(a.options.duration_s > 0)) throw UsageError("--duration expects positive seconds");
    } else if (f == "--scenario-dir") a.options.scenario_dir = val();
    else if (f == "--gate") {
      a.options.gate_sigmas = numberArg(f, val());
      if (!(a.options.gate_sigmas >= 0.0)) throw UsageError("--gate must be >= 0");
    } else if (f == "--robust-kernel") {
      a.options.robust_kernel = val();
      const std::string& k = a.options.robust_kernel;
      if (k != "none" && k != "huber" && k != "cauchy")
        throw UsageError("--robust-kernel must be none, huber or cauchy, got '" + k + "'");
    } else if (f == "--robust-threshold") {
      a.options.robust_threshold = numberArg(f, val());
      if (!(a.options.robust_threshold > 0)) throw UsageError("--robust-threshold expects a positive number");
    } else if (f == "--set") {
      const std::string v = val();
      const auto eq = v.find('=');
      if (eq == std::string::npos || eq == 0) throw UsageError("--set expects KEY=VALUE, got '" + v + "'");
      a.options.estimator_settings.push_back({v.substr(0, eq), v.substr(eq + 1)});
      try {
        EstimatorParams probe;
        probe.table().set(a.options.estimator_settings.back().first, a.options.estimator_settings.back().second);
      } catch (const std::exception& e) {
        throw UsageError(std::string("--set: ") + e.what());
      }
    } else {
      throw UsageError("unknown option '" + f + "'");
    }
  }
  if (a.out.empty()) throw UsageError("--out DIR is required");
  if (a.cell.scenario.empty()) throw UsageError("--scenario NAME is required");
  return a;
}

int runPaperCellTool(const PaperCellToolArgs& a) {
  namespace fs = std::filesystem;
  if (!fs::exists(a.data)) throw std::runtime_error("dataset folder " + a.data + " does not exist");
  const int max_bs = *std::max_element(a.cell.bs_counts.begin(), a.cell.bs_counts.end());
  loadStations(a.options.bs_file, max_bs);  // a bad file or BS count fails here, before any run
  std::error_code ec;
  fs::create_directories(a.out + "/trajectories", ec);
  if (ec) throw std::runtime_error("cannot create the cell folder " + a.out + ": " + ec.message());
  const Dataset data = loadDataset(a.data);
  const double flight_s = data.groundtruth.back().t_s - data.groundtruth.front().t_s;
  const std::vector<PaperRun> runs = runPaperCell(a.cell, data, a.options);
  const double used_s = a.options.duration_s > 0 ? std::min(a.options.duration_s, flight_s) : flight_s;
  writePaperCell(a.out, runs, used_s);
  size_t failed = 0;
  for (const auto& r : runs) {
    failed += !r.ok;
    if (!r.ok) std::fprintf(stderr, "paper_cell: %s %s %d BSs seed %d failed: %s\n", r.scenario.c_str(),
                            r.mode.c_str(), r.num_bs, r.seed, r.error.c_str());
  }
  return failed ? 3 : 0;
}

}  // namespace pipeline
}  // namespace til
