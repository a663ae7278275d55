// experiment: the paper's evaluation sweep. 3 scenarios x 2..5 BSs x TOA detection modes x seeds on one EuRoC
// flight, each run = 5G TOA ranges from the signal layer + the estimator (runOffline, in-process, the dataset loaded
// once, runs spread over worker threads), evaluated against the ground truth. Writes results.json (one record per
// configuration, mode and seed, the paper's value beside ours), results.csv, errors.csv (per-node errors of the
// smoothed trajectory, for box plots), trajectories/ (first seed) and a single-thread timing run.
// tools/experiment_report.py and tools/plot_experiment.py turn those into report.md and figures/ (scripts/experiment
// runs all three).
#include <sys/resource.h>
#include <sys/utsname.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#ifdef TIL_HAVE_FFTW_THREADS
#include <fftw3.h>
#endif

#include "toa_imu_localization/common/dataset_io.h"
#include "toa_imu_localization/eval/paper_reference.h"
#include "toa_imu_localization/eval/report.h"
#include "toa_imu_localization/pipeline/offline_run.h"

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
  --robust-kernel K    none | huber | cauchy on the range factors, threshold in sigmas via --robust-threshold
                       [none, as the paper; 3]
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
  std::string timing_run = "mmmagic_indoor_los/paper/5";
  bool quick = false, quiet = false;
};

struct Job {
  std::string scenario, mode;
  int num_bs = 5, seed = 1;
  std::string name() const {
    return scenario + "_" + mode + "_" + std::to_string(num_bs) + "bs_s" + std::to_string(seed);
  }
};

struct ToaStats {
  int bs_id = 0;
  size_t count = 0, missed = 0;
  double mean = NAN, std = NAN, max_abs = NAN;
};

struct TimingStats {
  size_t count = 0;
  double sum_s = NAN, mean_ms = NAN, median_ms = NAN, p95_ms = NAN, max_ms = NAN;
};

struct RunRecord {
  Job job;
  bool ok = false;
  std::string error;
  eval::EvaluationReport smoothed, online;
  double ate_aligned_smoothed = NAN, ate_aligned_online = NAN;
  std::vector<ToaStats> toa;
  TimingStats timing;
  double refine_ms = 0.0, wall_s = 0.0;
  size_t nodes = 0, range_factors = 0, damped = 0, failed = 0, warnings = 0;
  std::map<std::string, size_t> rejected;
  std::vector<eval::PosePair> pairs;  // smoothed, associated (for errors.csv and trajectories/)
};

TimingStats timingStats(std::vector<double> v) {
  TimingStats s;
  s.count = v.size();
  if (v.empty()) return s;
  s.sum_s = std::accumulate(v.begin(), v.end(), 0.0) / 1000.0;
  s.mean_ms = s.sum_s * 1000.0 / double(v.size());
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  s.median_ms = n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  s.p95_ms = v[std::min(n - 1, size_t(std::ceil(0.95 * double(n))) - 1)];
  s.max_ms = v.back();
  return s;
}

std::vector<ToaStats> toaStats(const std::vector<RangeMeasurement>& ranges, int num_bs) {
  std::vector<ToaStats> out(num_bs);
  std::vector<double> sum(num_bs, 0.0), sum2(num_bs, 0.0);
  for (int k = 0; k < num_bs; ++k) out[k].bs_id = k + 1, out[k].max_abs = 0.0;
  for (const auto& r : ranges) {
    if (r.bs_id < 1 || r.bs_id > num_bs) continue;
    ToaStats& s = out[r.bs_id - 1];
    if (!r.detected || !std::isfinite(r.range_m) || !std::isfinite(r.true_range_m)) {
      ++s.missed;
      continue;
    }
    const double e = r.range_m - r.true_range_m;
    ++s.count;
    sum[r.bs_id - 1] += e;
    sum2[r.bs_id - 1] += e * e;
    s.max_abs = std::max(s.max_abs, std::abs(e));
  }
  for (int k = 0; k < num_bs; ++k) {
    const double n = double(out[k].count);
    if (n < 1) continue;
    out[k].mean = sum[k] / n;
    // Sample std (n - 1), as MATLAB's std() that the paper's tables presumably used.
    out[k].std = n > 1 ? std::sqrt(std::max(0.0, (sum2[k] - n * out[k].mean * out[k].mean) / (n - 1))) : 0.0;
  }
  return out;
}

// ---- JSON helpers ----------------------------------------------------------------------------------------------
std::string num(double v) {
  if (!std::isfinite(v)) return "null";
  char b[40];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}
std::string str(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    if (c == '\n') { o += "\\n"; continue; }
    o += c;
  }
  return o + "\"";
}

std::string rpeJson(const eval::RelativeErrors& e) {
  return "{\"trans_m\": " + num(e.rmse_trans_m) + ", \"rot_deg\": " + num(e.rmse_rot_deg) +
         ", \"count\": " + std::to_string(e.count) + "}";
}

std::string evalJson(const eval::EvaluationReport& r, double ate_aligned) {
  const auto& p = r.position;
  std::ostringstream o;
  o << "{\"ate_m\": " << num(p.ate_rmse_m) << ", \"ate_aligned_m\": " << num(ate_aligned) << ", \"rmse_xyz_m\": ["
    << num(p.rmse_xyz_m.x()) << ", " << num(p.rmse_xyz_m.y()) << ", " << num(p.rmse_xyz_m.z())
    << "], \"mean_m\": " << num(p.mean_m) << ", \"median_m\": " << num(p.median_m) << ", \"max_m\": " << num(p.max_m)
    << ", \"rot_rmse_deg\": " << num(r.rotation.rmse_deg)
    << ", \"rot_rmse_roll_pitch_deg\": " << num(r.rotation.rmse_roll_pitch_deg)
    << ", \"rot_rmse_yaw_deg\": " << num(r.rotation.rmse_yaw_deg) << ", \"rot_max_deg\": " << num(r.rotation.max_deg)
    << ", \"rpe_consecutive\": " << rpeJson(r.rpe_consecutive) << ", \"rpe_1s\": " << rpeJson(r.rpe_delta)
    << ", \"count\": " << r.count << ", \"unmatched\": " << r.unmatched << "}";
  return o.str();
}

std::string timingJson(const TimingStats& t) {
  return "{\"updates\": " + std::to_string(t.count) + ", \"sum_s\": " + num(t.sum_s) + ", \"mean_ms\": " +
         num(t.mean_ms) + ", \"median_ms\": " + num(t.median_ms) + ", \"p95_ms\": " + num(t.p95_ms) +
         ", \"max_ms\": " + num(t.max_ms) + "}";
}

// Target of issue 5: paper mode -> ATE <= the paper's; refined mode with 5 BSs -> the fixed targets.
double targetAte(const Job& j) {
  if (j.mode == "paper") {
    eval::paper::TableIIIRow row;
    return eval::paper::tableIII(j.scenario, j.num_bs, &row) ? row.ate_m : NAN;
  }
  if (j.mode == "refined" && j.num_bs == 5) {
    const double t = eval::paper::refinedTarget5Bs(j.scenario);
    return t > 0 ? t : NAN;
  }
  return NAN;
}

std::string recordJson(const RunRecord& r) {
  std::ostringstream o;
  const Job& j = r.job;
  o << "{\"scenario\": " << str(j.scenario) << ", \"scenario_label\": " << str(eval::paper::scenarioLabel(j.scenario))
    << ", \"mode\": " << str(j.mode) << ", \"num_bs\": " << j.num_bs << ", \"seed\": " << j.seed
    << ", \"ok\": " << (r.ok ? "true" : "false");
  if (!r.ok) {
    o << ", \"error\": " << str(r.error) << "}";
    return o.str();
  }
  o << ",\n   \"smoothed\": " << evalJson(r.smoothed, r.ate_aligned_smoothed)
    << ",\n   \"online\": " << evalJson(r.online, r.ate_aligned_online);
  eval::paper::TableIIIRow p;
  if (eval::paper::tableIII(j.scenario, j.num_bs, &p)) {
    o << ",\n   \"paper\": {\"ate_m\": " << num(p.ate_m) << ", \"rmse_xyz_m\": [" << num(p.ex_m) << ", " << num(p.ey_m)
      << ", " << num(p.ez_m) << "], \"rpe_t_m\": " << num(p.rpe_t_m) << ", \"rpe_r_deg\": " << num(p.rpe_r_deg)
      << "}, \"ratio_ate\": " << num(r.smoothed.position.ate_rmse_m / p.ate_m);
  } else {
    o << ",\n   \"paper\": null, \"ratio_ate\": null";
  }
  const double target = targetAte(j);
  o << ", \"target_ate_m\": " << num(target) << ", \"target_met\": "
    << (std::isfinite(target) ? (r.smoothed.position.ate_rmse_m <= target ? "true" : "false") : "null");
  eval::paper::TableIIRow t2;
  const bool has2 = eval::paper::tableII(j.scenario, &t2);
  o << ",\n   \"toa\": [";
  for (size_t k = 0; k < r.toa.size(); ++k) {
    const auto& t = r.toa[k];
    o << (k ? ", " : "") << "{\"bs_id\": " << t.bs_id << ", \"count\": " << t.count << ", \"missed\": " << t.missed
      << ", \"mean_m\": " << num(t.mean) << ", \"std_m\": " << num(t.std) << ", \"max_abs_m\": " << num(t.max_abs)
      << ", \"paper_mean_m\": " << num(has2 && t.bs_id <= 5 ? t2.mean_m[t.bs_id - 1] : NAN)
      << ", \"paper_std_m\": " << num(has2 && t.bs_id <= 5 ? t2.std_m[t.bs_id - 1] : NAN) << "}";
  }
  o << "],\n   \"timing\": " << timingJson(r.timing) << ", \"refine_ms\": " << num(r.refine_ms)
    << ", \"wall_s\": " << num(r.wall_s) << ",\n   \"num_nodes\": " << r.nodes
    << ", \"num_range_factors\": " << r.range_factors << ", \"updates_damped\": " << r.damped
    << ", \"updates_failed\": " << r.failed << ", \"warnings\": " << r.warnings << ", \"rejected\": {";
  bool first = true;
  for (const auto& kv : r.rejected) {
    o << (first ? "" : ", ") << str(kv.first) << ": " << kv.second;
    first = false;
  }
  o << "}}";
  return o.str();
}

// ---- Machine description ---------------------------------------------------------------------------------------
std::string firstLineWith(const std::string& path, const std::string& key) {
  std::ifstream f(path);
  std::string line;
  while (std::getline(f, line))
    if (line.rfind(key, 0) == 0) {
      const auto c = line.find(':');
      std::string v = c == std::string::npos ? line : line.substr(c + 1);
      v.erase(0, v.find_first_not_of(" \t"));
      return v;
    }
  return "";
}

std::string readAll(const std::string& path) {
  std::ifstream f(path);
  std::string s;
  std::getline(f, s);
  return s;
}

std::string machineJson() {
  utsname u{};
  uname(&u);
  std::string os = firstLineWith("/etc/os-release", "PRETTY_NAME=");
  if (os.rfind("PRETTY_NAME=", 0) == 0) os = os.substr(12);
  os.erase(std::remove(os.begin(), os.end(), '"'), os.end());
  std::ostringstream o;
  o << "{\"cpu\": " << str(firstLineWith("/proc/cpuinfo", "model name"))
    << ", \"logical_cpus\": " << std::thread::hardware_concurrency() << ", \"kernel\": "
    << str(std::string(u.sysname) + " " + u.release + " " + u.machine) << ", \"os\": " << str(os)
    << ", \"memory\": " << str(firstLineWith("/proc/meminfo", "MemTotal")) << ", \"compiler\": " << str(__VERSION__)
#ifdef NDEBUG
    << ", \"build\": \"Release (NDEBUG)\""
#else
    << ", \"build\": \"assertions on (not a Release build)\""
#endif
    << "}";
  return o.str();
}

// CPU seconds (user + system) this process has used so far, all threads.
double processCpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

std::string nowIso() {
  char b[64];
  const std::time_t t = std::time(nullptr);
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return b;
}

// ---- One run ---------------------------------------------------------------------------------------------------
// FFTW's planner (called inside range generation) is not thread-safe. With libfftw3_threads it is made so once at
// start-up (fftw_make_planner_thread_safe); otherwise range generation runs one at a time under this mutex.
std::mutex g_radio_mutex;
#ifdef TIL_HAVE_FFTW_THREADS
constexpr bool kSerializeRadio = false;
#else
constexpr bool kSerializeRadio = true;
#endif

RunRecord runOne(const Job& j, const Dataset& data, const Args& a) {
  const double duration_s = a.duration;
  RunRecord rec;
  rec.job = j;
  const auto t_start = std::chrono::steady_clock::now();
  try {
    const auto base = pipeline::toaRangeSource(a.scenario_dir, j.scenario, j.mode, std::uint64_t(j.seed));
    const pipeline::RangeSource serialized = [&base](const Trajectory& gt, const std::vector<double>& epochs,
                                                     const std::vector<StationConfig>& bss) {
      if (!kSerializeRadio) return base(gt, epochs, bss);
      std::lock_guard<std::mutex> lock(g_radio_mutex);
      return base(gt, epochs, bss);
    };
    pipeline::OfflineOptions opt;
    opt.stations = loadStations(a.bs_file, j.num_bs);
    opt.duration_s = duration_s;
    opt.estimator.range_robust_kernel = a.robust_kernel;
    opt.estimator.range_robust_threshold = a.robust_threshold;
    size_t warnings = 0;
    const auto res = pipeline::runOffline(data, opt, serialized, [&warnings](const std::string&) { ++warnings; });
    eval::EvaluationOptions eo;  // nearest ground-truth pose within 20 ms, unaligned: the paper's evaluation
    rec.smoothed = eval::evaluateTrajectory(res.smoothed, data.groundtruth, eo);
    rec.online = eval::evaluateTrajectory(res.online, data.groundtruth, eo);
    eval::EvaluationOptions ea = eo;
    ea.align = true;
    rec.ate_aligned_smoothed = eval::evaluateTrajectory(res.smoothed, data.groundtruth, ea).position.ate_rmse_m;
    rec.ate_aligned_online = eval::evaluateTrajectory(res.online, data.groundtruth, ea).position.ate_rmse_m;
    rec.toa = toaStats(res.ranges, j.num_bs);
    rec.timing = timingStats(res.update_ms);
    rec.refine_ms = res.refine_ms;
    rec.nodes = res.num_nodes;
    rec.range_factors = res.num_range_factors;
    rec.damped = res.damped_updates;
    rec.failed = res.failed_updates;
    rec.rejected = res.rejected;
    rec.warnings = warnings;
    rec.pairs = eval::associate(res.smoothed, data.groundtruth, eo.association);
    rec.ok = true;
  } catch (const std::exception& e) {
    rec.error = e.what();
  }
  rec.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return rec;
}

std::ofstream openOut(const std::string& path) {
  std::ofstream f(path, std::ios::trunc);
  if (!f) throw std::runtime_error("cannot write " + path);
  return f;
}

void checkWritten(std::ofstream& f, const std::string& path) {
  f.flush();
  if (!f) throw std::runtime_error("failed writing " + path);
}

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

bool parseTimingRun(const std::string& s, Job* j) {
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
         j->num_bs >= 1 && j->num_bs <= 5;
}

}  // namespace

int main(int argc, char** argv) {
  const Args a = parse(argc, argv);
#ifdef TIL_HAVE_FFTW_THREADS
  fftw_make_planner_thread_safe();
#endif
  Job timing_job;
  const bool do_timing = a.timing_run != "none";
  if (do_timing && !parseTimingRun(a.timing_run, &timing_job))
    usageError("--timing-run expects SCENARIO/MODE/K or none, got '" + a.timing_run + "'");
  timing_job.seed = a.first_seed;
  try {
    // The results folder: created if missing; a path that cannot be written is an error naming it, before any run.
    std::error_code ec;
    fs::create_directories(a.out + "/trajectories", ec);
    if (ec) throw std::runtime_error("cannot create the results folder " + a.out + ": " + ec.message());
    {
      std::ofstream probe(a.out + "/.write_test");
      if (!probe) throw std::runtime_error("the results folder " + a.out + " is not writable");
    }
    fs::remove(a.out + "/.write_test");

    if (!fs::exists(a.data)) throw std::runtime_error("dataset folder " + a.data + " does not exist");
    const Dataset data = loadDataset(a.data);
    for (int k : a.bs) loadStations(a.bs_file, k);  // a bad file or BS count fails here, before the sweep

    std::vector<Job> jobs;
    for (const auto& s : a.scenarios)
      for (int k : a.bs)
        for (const auto& m : a.modes)
          for (int i = 0; i < a.seeds; ++i) jobs.push_back({s, m, k, a.first_seed + i});

    const double flight_s = data.groundtruth.back().t_s - data.groundtruth.front().t_s;
    std::ofstream log = openOut(a.out + "/sweep.log");
    if (!a.quiet)
      std::fprintf(stderr, "experiment: %zu runs (%zu scenarios x %zu BS counts x %zu modes x %d seeds) on %s "
                   "(%.1f s%s), %d threads\n",
                   jobs.size(), a.scenarios.size(), a.bs.size(), a.modes.size(), a.seeds, a.data.c_str(),
                   a.duration > 0 ? std::min(a.duration, flight_s) : flight_s,
                   a.duration > 0 ? " stretch" : "", a.threads);
    const std::string load_start = readAll("/proc/loadavg");

    // Execution order: fewest BSs first. Those runs are the slowest (the under-constrained directions keep the
    // smoother relinearising), so starting them first balances the workers; records keep the canonical order.
    std::vector<size_t> order(jobs.size());
    std::iota(order.begin(), order.end(), size_t(0));
    std::stable_sort(order.begin(), order.end(), [&](size_t x, size_t y) { return jobs[x].num_bs < jobs[y].num_bs; });
    std::vector<RunRecord> records(jobs.size());
    std::atomic<size_t> next{0};
    std::mutex print_mutex;
    size_t done = 0;
    const auto sweep_start = std::chrono::steady_clock::now();
    const double cpu_start = processCpuSeconds();
    const auto worker = [&]() {
      for (;;) {
        const size_t n = next++;
        if (n >= jobs.size()) return;
        const size_t i = order[n];
        RunRecord r = runOne(jobs[i], data, a);
        std::lock_guard<std::mutex> lock(print_mutex);
        ++done;
        char line[512];
        const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - sweep_start).count();
        if (r.ok)
          std::snprintf(line, sizeof line,
                        "[%3zu/%zu] %-24s %-7s %d BSs seed %d: ATE %.4f m (online %.4f), RPE %.4f m %.3f deg, "
                        "%.1f s run, %.0f s elapsed",
                        done, jobs.size(), jobs[i].scenario.c_str(), jobs[i].mode.c_str(), jobs[i].num_bs,
                        jobs[i].seed, r.smoothed.position.ate_rmse_m, r.online.position.ate_rmse_m,
                        r.smoothed.rpe_consecutive.rmse_trans_m, r.smoothed.rpe_consecutive.rmse_rot_deg, r.wall_s,
                        el);
        else
          std::snprintf(line, sizeof line, "[%3zu/%zu] %s: FAILED: %s", done, jobs.size(), jobs[i].name().c_str(),
                        r.error.c_str());
        if (!a.quiet) std::fprintf(stderr, "%s\n", line);
        log << line << "\n";
        records[i] = std::move(r);
      }
    };
    std::vector<std::thread> pool;
    const int nthreads = std::max(1, std::min<int>(a.threads, int(jobs.size())));
    for (int t = 0; t < nthreads; ++t) pool.emplace_back(worker);
    for (auto& t : pool) t.join();
    const double sweep_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - sweep_start).count();
    const double sweep_cpu_s = processCpuSeconds() - cpu_start;
    const std::string load_end = readAll("/proc/loadavg");

    // A separate single-thread run of one configuration: per-update timings without a second worker on the cores.
    RunRecord timing;
    if (do_timing) {
      if (!a.quiet)
        std::fprintf(stderr, "experiment: timing run %s alone on one thread\n", timing_job.name().c_str());
      timing = runOne(timing_job, data, a);
      if (!timing.ok) throw std::runtime_error("the timing run " + timing_job.name() + " failed: " + timing.error);
    }

    // results.json
    size_t failed = 0;
    {
      const std::string path = a.out + "/results.json";
      std::ofstream f = openOut(path);
      std::vector<double> all_ms;
      f << "{\n \"generated\": " << str(nowIso()) << ",\n \"data\": " << str(a.data) << ",\n \"scenario_dir\": " << str(a.scenario_dir) << ",\n \"range_robust_kernel\": " << str(a.robust_kernel)
        << ", \"range_robust_threshold\": " << num(a.robust_threshold)
        << ",\n \"duration_s\": " << num(a.duration > 0 ? std::min(a.duration, flight_s) : flight_s)
        << ",\n \"quick\": " << (a.quick ? "true" : "false") << ",\n \"seeds\": " << a.seeds
        << ", \"first_seed\": " << a.first_seed << ", \"threads\": " << nthreads
        << ", \"radio_serialized\": " << (kSerializeRadio ? "true" : "false") << ",\n \"num_runs\": " << jobs.size()
        << ",\n \"sweep_wall_s\": " << num(sweep_s) << ", \"sweep_cpu_s\": " << num(sweep_cpu_s) << ",\n \"loadavg_start\": " << str(load_start)
        << ", \"loadavg_end\": " << str(load_end) << ",\n \"machine\": " << machineJson()
        << ",\n \"evaluation\": {\"association\": \"nearest\", \"max_dt_s\": 0.02, \"aligned\": false, "
           "\"rpe_consecutive\": \"consecutive 10 Hz nodes\", \"rpe_1s\": \"1 s apart\"}"
        << ",\n \"paper_timing\": {\"sum_s\": " << num(eval::paper::kTimingSum_s)
        << ", \"mean_ms\": " << num(eval::paper::kTimingMean_ms)
        << ", \"median_ms\": " << num(eval::paper::kTimingMedian_ms) << "}";
      if (do_timing)
        f << ",\n \"timing_run\": {\"scenario\": " << str(timing_job.scenario) << ", \"mode\": " << str(timing_job.mode)
          << ", \"num_bs\": " << timing_job.num_bs << ", \"seed\": " << timing_job.seed
          << ", \"threads\": 1, \"timing\": " << timingJson(timing.timing) << ", \"refine_ms\": "
          << num(timing.refine_ms) << ", \"ate_m\": " << num(timing.smoothed.position.ate_rmse_m) << "}";
      f << ",\n \"records\": [\n";
      for (size_t i = 0; i < records.size(); ++i) {
        f << "  " << recordJson(records[i]) << (i + 1 < records.size() ? ",\n" : "\n");
        failed += !records[i].ok;
      }
      f << " ]\n}\n";
      checkWritten(f, path);
    }
    // results.csv: one line per run.
    {
      const std::string path = a.out + "/results.csv";
      std::ofstream f = openOut(path);
      f << "scenario,mode,num_bs,seed,ok,ate_m,ex_m,ey_m,ez_m,ate_aligned_m,median_m,max_m,rpe_t_m,rpe_r_deg,"
           "rpe1s_t_m,rpe1s_r_deg,rot_rmse_deg,rot_roll_pitch_deg,rot_yaw_deg,ate_online_m,ex_online_m,ey_online_m,"
           "ez_online_m,paper_ate_m,ratio_ate,target_ate_m,target_met,update_sum_s,update_mean_ms,update_median_ms,"
           "update_p95_ms,update_max_ms,updates_damped,updates_failed\n";
      for (const auto& r : records) {
        const Job& j = r.job;
        f << j.scenario << "," << j.mode << "," << j.num_bs << "," << j.seed << "," << (r.ok ? 1 : 0);
        if (!r.ok) {
          f << std::string(29, ',') << "\n";
          continue;
        }
        const auto& s = r.smoothed;
        const auto& o = r.online;
        eval::paper::TableIIIRow p{NAN, NAN, NAN, NAN, NAN, NAN};
        eval::paper::tableIII(j.scenario, j.num_bs, &p);
        const double target = targetAte(j);
        const auto c = [](double v) { return std::isfinite(v) ? num(v) : std::string(); };
        f << "," << c(s.position.ate_rmse_m) << "," << c(s.position.rmse_xyz_m.x()) << ","
          << c(s.position.rmse_xyz_m.y()) << "," << c(s.position.rmse_xyz_m.z()) << "," << c(r.ate_aligned_smoothed)
          << "," << c(s.position.median_m) << "," << c(s.position.max_m) << "," << c(s.rpe_consecutive.rmse_trans_m)
          << "," << c(s.rpe_consecutive.rmse_rot_deg) << "," << c(s.rpe_delta.rmse_trans_m) << ","
          << c(s.rpe_delta.rmse_rot_deg) << "," << c(s.rotation.rmse_deg) << "," << c(s.rotation.rmse_roll_pitch_deg)
          << "," << c(s.rotation.rmse_yaw_deg) << "," << c(o.position.ate_rmse_m) << ","
          << c(o.position.rmse_xyz_m.x()) << "," << c(o.position.rmse_xyz_m.y()) << ","
          << c(o.position.rmse_xyz_m.z()) << "," << c(p.ate_m) << "," << c(s.position.ate_rmse_m / p.ate_m) << ","
          << c(target) << ","
          << (std::isfinite(target) ? (s.position.ate_rmse_m <= target ? "1" : "0") : "") << ","
          << c(r.timing.sum_s) << "," << c(r.timing.mean_ms) << "," << c(r.timing.median_ms) << ","
          << c(r.timing.p95_ms) << "," << c(r.timing.max_ms) << "," << r.damped << "," << r.failed << "\n";
      }
      checkWritten(f, path);
    }
    // errors.csv: signed per-axis error of every smoothed node of every run (box plots, error over time).
    {
      const std::string path = a.out + "/errors.csv";
      std::ofstream f = openOut(path);
      f << "scenario,mode,num_bs,seed,t_s,err_x_m,err_y_m,err_z_m,err_m\n";
      char b[160];
      for (const auto& r : records) {
        if (!r.ok) continue;
        const double t0 = r.pairs.empty() ? 0.0 : r.pairs.front().t_s;
        for (const auto& p : r.pairs) {
          const Vec3 e = p.est.p_body_in_world - p.gt.p_body_in_world;
          std::snprintf(b, sizeof b, ",%d,%d,%.2f,%.5f,%.5f,%.5f,%.5f\n", r.job.num_bs, r.job.seed, p.t_s - t0, e.x(),
                        e.y(), e.z(), e.norm());
          f << r.job.scenario << "," << r.job.mode << b;
        }
      }
      checkWritten(f, path);
    }
    // trajectories/: estimate and associated ground truth (position, attitude wxyz) of the first seed's runs.
    for (const auto& r : records) {
      if (!r.ok || r.job.seed != a.first_seed) continue;
      const std::string path = a.out + "/trajectories/" + r.job.scenario + "_" + r.job.mode + "_" +
                               std::to_string(r.job.num_bs) + "bs.csv";
      std::ofstream f = openOut(path);
      f << "t_s,x,y,z,qw,qx,qy,qz,gt_x,gt_y,gt_z,gt_qw,gt_qx,gt_qy,gt_qz\n";
      char b[400];
      const double t0 = r.pairs.empty() ? 0.0 : r.pairs.front().t_s;
      for (const auto& p : r.pairs) {
        const auto& e = p.est;
        const auto& g = p.gt;
        std::snprintf(b, sizeof b, "%.3f,%.5f,%.5f,%.5f,%.6f,%.6f,%.6f,%.6f,%.5f,%.5f,%.5f,%.6f,%.6f,%.6f,%.6f\n",
                      p.t_s - t0, e.p_body_in_world.x(), e.p_body_in_world.y(), e.p_body_in_world.z(),
                      e.q_world_body.w(), e.q_world_body.x(), e.q_world_body.y(), e.q_world_body.z(),
                      g.p_body_in_world.x(), g.p_body_in_world.y(), g.p_body_in_world.z(), g.q_world_body.w(),
                      g.q_world_body.x(), g.q_world_body.y(), g.q_world_body.z());
        f << b;
      }
      checkWritten(f, path);
    }
    if (!a.quiet)
      std::fprintf(stderr, "experiment: %zu runs in %.1f s (%d threads, %.1f CPU s), %zu failed; results in %s\n",
                   jobs.size(), sweep_s, nthreads, sweep_cpu_s, failed, a.out.c_str());
    log << "sweep: " << jobs.size() << " runs in " << sweep_s << " s, " << failed << " failed\n";
    return failed ? 3 : 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "experiment: error: %s\n", e.what());
    return 1;
  }
}
