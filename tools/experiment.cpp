// experiment: the paper's evaluation sweep. 3 scenarios x 2..5 BSs x TOA detection modes x seeds on one EuRoC
// flight, each run = 5G TOA ranges from the signal layer + the estimator (runOffline, in-process, the dataset loaded
// once, runs spread over worker threads), evaluated against the ground truth. Writes results.json (one record per
// configuration, mode and seed, the paper's value beside ours), results.csv, errors.csv (per-node errors of the
// smoothed trajectory, for box plots), trajectories/ (first seed) and a single-thread timing run.
// This file is the command line only: the job grid and the worker pool are experiment/sweep.h, the statistics
// eval/statistics.h, the output files experiment/sweep_report.h.
// tools/experiment_report.py and tools/plot_experiment.py turn those into report.md and figures/ (scripts/experiment
// runs all three).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#ifdef TIL_HAVE_FFTW_THREADS
#include <fftw3.h>
#endif

#include "toa_imu_localization/io/dataset_io.h"
#include "toa_imu_localization/common/machine_info.h"
#include "toa_imu_localization/eval/paper_reference.h"
#include "toa_imu_localization/common/deployment.h"
#include "toa_imu_localization/estimation/estimator.h"
#include "toa_imu_localization/experiment/sweep.h"
#include "toa_imu_localization/experiment/sweep_report.h"

using namespace til;
namespace fs = std::filesystem;

namespace {

const char* kUsage = R"(Usage: experiment --out DIR [options]
The paper's sweep: scenarios x BS counts x TOA detection modes x seeds on one EuRoC flight (runs in-process, in
parallel), evaluated against its ground truth (nearest pose within 20 ms, unaligned ATE as the paper).
Writes DIR/results.json, DIR/results.csv, DIR/errors.csv, DIR/trajectories/*.csv (first seed), DIR/sweep.log.
  --out DIR            results folder (created)
  --data DIR           EuRoC folder [data/euroc_V1_01_easy]
  --seeds N            seeds 1..N [5]    (--first-seed S: S..S+N-1)
  --scenarios A,B      [quadriga_industrial_los,3gpp_38901_indoor_los,mmmagic_indoor_los]
  --bs 2,3,4,5         BS counts: the first K stations of --bs-file [2,3,4,5]
  --bs-file FILE       deployment file: the base stations [config/base_stations.yaml]
  --modes paper,refined  TOA detection modes [paper,refined]
  --duration S         use the first S seconds of the flight [all]
  --scenario-dir DIR   folder of the scenario YAML files [config/scenarios]
  --gate SIGMAS        innovation gate on the ranges [0: none, as the paper; the estimator's default is 4]
  --robust-kernel K    none | huber | cauchy on the range factors, threshold in sigmas via --robust-threshold
                       [none, as the paper; 3]
  --set KEY=VALUE      an estimator setting (EstimatorParams keys, e.g. range_bias_model=random_walk; repeatable)
  --threads N          worker threads [2]
  --timing-run SCENARIO/MODE/K  the configuration timed alone on one thread after the sweep
                       [mmmagic_indoor_los/paper/5]; "none" to skip
  --quick              reduced set for tests: 1 seed, 5 BSs, mmMAGIC and 3GPP, 30 s
  --quiet              no progress lines
  -h, --help           this text
)";

[[noreturn]] void usageError(const std::string& m) {
  std::fprintf(stderr, "experiment: %s\n%s", m.c_str(), kUsage);
  std::exit(2);
}

std::vector<std::string> splitList(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

long parseInt(const std::string& flag, const std::string& v, long lo, long hi) {
  char* end = nullptr;
  const long x = std::strtol(v.c_str(), &end, 10);
  if (v.empty() || *end != '\0' || x < lo || x > hi)
    usageError(flag + " expects an integer in " + std::to_string(lo) + ".." + std::to_string(hi) + ", got '" + v + "'");
  return x;
}

struct Args {
  std::string out, data = TIL_EUROC_DIR, scenario_dir = std::string(TIL_SOURCE_DIR) + "/config/scenarios";
  std::string bs_file = TIL_DEFAULT_BS_FILE;
  int seeds = 5, first_seed = 1, threads = 2;
  std::vector<std::string> scenarios{eval::paper::scenarioNames().begin(), eval::paper::scenarioNames().end()};
  std::vector<int> bs{2, 3, 4, 5};
  std::vector<std::string> modes{"paper", "refined"};
  double duration = 0.0;
  std::string robust_kernel = "none";
  double robust_threshold = 3.0;
  double gate_sigmas = 0.0;
  std::vector<std::pair<std::string, std::string>> settings;
  std::string timing_run = "mmmagic_indoor_los/paper/5";
  bool quick = false, quiet = false;
};

Args parse(int argc, char** argv) {
  Args a;
  bool seeds_set = false, bs_set = false, scen_set = false, dur_set = false;
  for (int i = 1; i < argc; ++i) {
    const std::string f = argv[i];
    const auto val = [&]() -> std::string {
      if (i + 1 >= argc) usageError(f + " needs a value");
      return argv[++i];
    };
    if (f == "-h" || f == "--help") {
      std::fputs(kUsage, stdout);
      std::exit(0);
    } else if (f == "--out") a.out = val();
    else if (f == "--data") a.data = val();
    else if (f == "--seeds") a.seeds = int(parseInt(f, val(), 1, 1000)), seeds_set = true;
    else if (f == "--first-seed") a.first_seed = int(parseInt(f, val(), 0, 1000000));
    else if (f == "--threads") a.threads = int(parseInt(f, val(), 1, 64));
    else if (f == "--scenarios") {
      a.scenarios = splitList(val());
      scen_set = true;
      for (const auto& s : a.scenarios)
        if (eval::paper::scenarioLabel(s) == s) usageError("--scenarios: unknown scenario '" + s + "'");
    } else if (f == "--bs") {
      a.bs.clear();
      for (const auto& s : splitList(val())) a.bs.push_back(int(parseInt("--bs", s, 1, 64)));
      bs_set = true;
    } else if (f == "--modes") {
      a.modes = splitList(val());
      for (const auto& m : a.modes)
        if (m != "paper" && m != "refined") usageError("--modes: expected paper and/or refined, got '" + m + "'");
    } else if (f == "--duration") {
      const std::string v = val();
      char* end = nullptr;
      a.duration = std::strtod(v.c_str(), &end);
      if (v.empty() || *end || !(a.duration > 0)) usageError("--duration expects positive seconds, got '" + v + "'");
      dur_set = true;
    } else if (f == "--timing-run") a.timing_run = val();
    else if (f == "--scenario-dir") a.scenario_dir = val();
    else if (f == "--bs-file") a.bs_file = val();
    else if (f == "--robust-kernel") {
      a.robust_kernel = val();
      if (a.robust_kernel != "none" && a.robust_kernel != "huber" && a.robust_kernel != "cauchy")
        usageError("--robust-kernel must be none, huber or cauchy, got '" + a.robust_kernel + "'");
    } else if (f == "--set") {
      const std::string v = val();
      const auto eq = v.find('=');
      if (eq == std::string::npos || eq == 0) usageError("--set expects KEY=VALUE, got '" + v + "'");
      a.settings.push_back({v.substr(0, eq), v.substr(eq + 1)});
      try {
        pipeline::EstimatorParams probe;
        probe.table().set(a.settings.back().first, a.settings.back().second);
      } catch (const std::exception& e) {
        usageError(std::string("--set: ") + e.what());
      }
    } else if (f == "--gate") {
      a.gate_sigmas = std::stod(val());
      if (!(a.gate_sigmas >= 0.0)) usageError("--gate must be >= 0");
    } else if (f == "--robust-threshold") {
      const std::string v = val();
      char* end = nullptr;
      a.robust_threshold = std::strtod(v.c_str(), &end);
      if (v.empty() || *end || !(a.robust_threshold > 0)) usageError("--robust-threshold expects a positive number");
    }
    else if (f == "--quick") a.quick = true;
    else if (f == "--quiet") a.quiet = true;
    else usageError("unknown option '" + f + "'");
  }
  if (a.out.empty()) usageError("--out DIR is required");
  if (a.scenarios.empty() || a.bs.empty() || a.modes.empty()) usageError("empty --scenarios, --bs or --modes");
  if (a.quick) {
    if (!seeds_set) a.seeds = 1;
    if (!bs_set) a.bs = {5};
    if (!scen_set) a.scenarios = {"3gpp_38901_indoor_los", "mmmagic_indoor_los"};
    if (!dur_set) a.duration = 30.0;
  }
  return a;
}

bool parseTimingRun(const std::string& s, pipeline::SweepJob* j) {
  const auto p1 = s.find('/'), p2 = s.rfind('/');
  if (p1 == std::string::npos || p2 == p1) return false;
  j->scenario = s.substr(0, p1);
  j->mode = s.substr(p1 + 1, p2 - p1 - 1);
  try {
    j->num_bs = std::stoi(s.substr(p2 + 1));
  } catch (...) {
    return false;
  }
  return eval::paper::scenarioLabel(j->scenario) != j->scenario && (j->mode == "paper" || j->mode == "refined") &&
         j->num_bs >= 1;
}

// The results folder: created if missing; a path that cannot be written is an error naming it, before any run.
void prepareResultsFolder(const std::string& out) {
  std::error_code ec;
  fs::create_directories(out + "/trajectories", ec);
  if (ec) throw std::runtime_error("cannot create the results folder " + out + ": " + ec.message());
  {
    std::ofstream probe(out + "/.write_test");
    if (!probe) throw std::runtime_error("the results folder " + out + " is not writable");
  }
  fs::remove(out + "/.write_test");
}

pipeline::SweepOptions sweepOptions(const Args& a) {
  pipeline::SweepOptions opt;
  opt.scenario_dir = a.scenario_dir;
  opt.bs_file = a.bs_file;
  opt.duration_s = a.duration;
  opt.robust_kernel = a.robust_kernel;
  opt.robust_threshold = a.robust_threshold;
  opt.gate_sigmas = a.gate_sigmas;
  opt.estimator_settings = a.settings;
#ifdef TIL_HAVE_FFTW_THREADS
  fftw_make_planner_thread_safe();
  opt.serialize_radio = false;
#else
  opt.serialize_radio = true;  // FFTW's planner is not thread-safe without libfftw3_threads
#endif
  return opt;
}

// What the results say about the sweep besides its runs (the machine, the flight, the grid).
pipeline::SweepDescription describe(const Args& a, const Dataset& data, const pipeline::SweepOptions& opt, size_t jobs) {
  const double flight_s = data.groundtruth.back().t_s - data.groundtruth.front().t_s;
  pipeline::SweepDescription d;
  d.data = a.data;
  d.options = opt;
  d.duration_s = a.duration > 0 ? std::min(a.duration, flight_s) : flight_s;
  d.quick = a.quick;
  d.seeds = a.seeds;
  d.first_seed = a.first_seed;
  d.threads = std::max(1, std::min<int>(a.threads, int(jobs)));
  d.machine = machineInfo();
  d.loadavg_start = loadAverage();
  if (!a.quiet)
    std::fprintf(stderr, "experiment: %zu runs (%zu scenarios x %zu BS counts x %zu modes x %d seeds) on %s "
                 "(%.1f s%s), %d threads\n",
                 jobs, a.scenarios.size(), a.bs.size(), a.modes.size(), a.seeds, a.data.c_str(), d.duration_s,
                 a.duration > 0 ? " stretch" : "", a.threads);
  return d;
}

// One line of progress per finished run, on stderr (unless --quiet) and in sweep.log.
std::string progressLine(size_t done, size_t jobs, const pipeline::SweepRun& r, double elapsed_s) {
  char line[512];
  if (r.ok)
    std::snprintf(line, sizeof line,
                  "[%3zu/%zu] %-24s %-7s %d BSs seed %d: ATE %.4f m (online %.4f), RPE %.4f m %.3f deg, "
                  "%.1f s run, %.0f s elapsed",
                  done, jobs, r.job.scenario.c_str(), r.job.mode.c_str(), r.job.num_bs, r.job.seed,
                  r.smoothed.position.ate_rmse_m, r.online.position.ate_rmse_m,
                  r.smoothed.rpe_consecutive.rmse_trans_m, r.smoothed.rpe_consecutive.rmse_rot_deg, r.wall_s, elapsed_s);
  else
    std::snprintf(line, sizeof line, "[%3zu/%zu] %s: FAILED: %s", done, jobs, r.job.name().c_str(), r.error.c_str());
  return line;
}

}  // namespace

int main(int argc, char** argv) {
  const Args a = parse(argc, argv);
  pipeline::SweepJob timing_job;
  const bool do_timing = a.timing_run != "none";
  if (do_timing && !parseTimingRun(a.timing_run, &timing_job))
    usageError("--timing-run expects SCENARIO/MODE/K or none, got '" + a.timing_run + "'");
  timing_job.seed = a.first_seed;
  try {
    prepareResultsFolder(a.out);
    if (!fs::exists(a.data)) throw std::runtime_error("dataset folder " + a.data + " does not exist");
    const Dataset data = loadDataset(a.data);
    for (int k : a.bs) loadStations(a.bs_file, k);  // a bad file or BS count fails here, before the sweep
    if (do_timing) loadStations(a.bs_file, timing_job.num_bs);
    const std::vector<pipeline::SweepJob> jobs = pipeline::jobGrid(a.scenarios, a.bs, a.modes, a.first_seed, a.seeds);
    const pipeline::SweepOptions opt = sweepOptions(a);
    std::ofstream log(a.out + "/sweep.log", std::ios::trunc);
    if (!log) throw std::runtime_error("cannot write " + a.out + "/sweep.log");
    pipeline::SweepDescription d = describe(a, data, opt, jobs.size());
    const auto sweep_start = std::chrono::steady_clock::now();
    const double cpu_start = processCpuSeconds();
    const auto progress = [&](size_t done, const pipeline::SweepRun& r) {
      const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - sweep_start).count();
      const std::string line = progressLine(done, jobs.size(), r, el);
      if (!a.quiet) std::fprintf(stderr, "%s\n", line.c_str());
      log << line << "\n";
    };
    const std::vector<pipeline::SweepRun> runs = pipeline::runSweep(jobs, data, opt, a.threads, progress);
    d.sweep_wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - sweep_start).count();
    d.sweep_cpu_s = processCpuSeconds() - cpu_start;
    d.loadavg_end = loadAverage();
    // A separate single-thread run of one configuration: per-update timings without a second worker on the cores.
    if (do_timing) {
      if (!a.quiet) std::fprintf(stderr, "experiment: timing run %s alone on one thread\n", timing_job.name().c_str());
      d.timing_run = pipeline::runSweepJob(timing_job, data, opt);
      d.has_timing_run = true;
      if (!d.timing_run.ok) throw std::runtime_error("the timing run " + timing_job.name() + " failed: " + d.timing_run.error);
    }
    d.generated = nowIsoUtc();
    pipeline::writeSweepResults(a.out, d, runs);
    size_t failed = 0;
    for (const auto& r : runs) failed += !r.ok;
    if (!a.quiet)
      std::fprintf(stderr, "experiment: %zu runs in %.1f s (%d threads, %.1f CPU s), %zu failed; results in %s\n",
                   jobs.size(), d.sweep_wall_s, d.threads, d.sweep_cpu_s, failed, a.out.c_str());
    log << "sweep: " << jobs.size() << " runs in " << d.sweep_wall_s << " s, " << failed << " failed\n";
    return failed ? 3 : 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "experiment: error: %s\n", e.what());
    return 1;
  }
}
