// offline_run: run the TOA + IMU estimator on a recorded or synthetic flight and write trajectories, timings
// and metrics. See --help.
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <numeric>
#include <sstream>

#include "toa_imu_localization/common/dataset_io.h"
#include "toa_imu_localization/common/synthetic.h"
#include "toa_imu_localization/eval/metrics.h"
#include "toa_imu_localization/eval/report.h"
#include "toa_imu_localization/pipeline/offline_run.h"
#include "toa_imu_localization/pipeline/stream_estimators.h"
#include <sys/resource.h>

using namespace til;
namespace fs = std::filesystem;

namespace {

const char* kUsage = R"(Usage: scripts/offline_run [options] --out DIR

Runs the factor-graph estimator (IMU preintegration + TOA ranges, incremental smoother), or one of the baselines
(--estimator), on a flight and writes
  DIR/metrics.json      ATE (unaligned) and per-axis RMSE of the smoothed and online trajectories, timings,
                        rejected inputs
  DIR/smoothed_tum.txt  final estimate of every node (TUM: t x y z qx qy qz qw)
  DIR/online_tum.txt    newest node right after each update
  DIR/timing.json       per-update time [ms]
  DIR/problem/          the exact problem for other solvers (docs/problem_format.md; graph and gtsam only)
With a baseline (pf, eskf, multilateration) smoothed_tum.txt and online_tum.txt both hold the filter's own
estimates (10 Hz epochs; multilateration: the 5 Hz fixes, position only). metrics.json has the same keys for every
estimator plus "estimator", "evaluation" (ATE, E_x/E_y/E_z, rotation RMSE, RPE consecutive / 1 s; rotation
entries null without an attitude), "has_orientation", "diagnostics", "cpu_s" and "max_rss_kb" (this process).

Options:
  --data DIR          EuRoC ASL folder (mav0/ layout, or the flat imu0.csv + groundtruth files); default: the
                      embedded synthetic flight (generated with --seed into DIR/data)
  --bs-file FILE      deployment file: the base stations (default: config/base_stations.yaml, the paper's five)
  --num-bs K          use the first K base stations of --bs-file (default: all of them)
  --range-sigma S     Gaussian range noise [m] (default 0.18)
  --seed N            seed of the range noise (and of the synthetic flight) (default 1)
  --scenario NAME     5G NR TOA ranges from the signal layer instead of Gaussian noise: quadriga_industrial_los,
                      3gpp_38901_indoor_los or mmmagic_indoor_los (config/scenarios/NAME.yaml)
  --mode paper|refined  TOA detector with --scenario (default paper)
  --duration S        use only the first S seconds of the flight (default: all)
  --imu-noise-scale X synthetic flight only: its IMU white noise and bias random walks are X times the ADIS16448
                      densities (default 1; the estimators keep their own noise settings)
  --relin-threshold X relinearisation threshold of the smoother (default 0.1)
  --integration-sigma X  IMU integration uncertainty density (default 1e-4)
  --estimator NAME    graph (default), pf (MRPT particle filter), eskf (error-state Kalman filter),
                      multilateration (per-epoch Gauss-Newton), gtsam (GTSAM iSAM2 on the dumped problem, with
                      the project's .venv/bin/python; falls back to QR if Cholesky throws); docs/baselines.md
  --set KEY=VALUE     a baseline setting (repeatable), e.g. --set particles=2000 --set acc_noise=0.3; an unknown
                      key is an error that lists the valid ones
  --batch-check       also solve the final graph with batch Levenberg-Marquardt and report the difference
  --quiet             no progress output
  -h, --help          this text
)";

struct Args {
  std::string data, out, scenario, mode = "paper";
  std::string bs_file = TIL_DEFAULT_BS_FILE;
  int num_bs = 0;  // 0: all stations of bs_file
  double sigma = 0.18;
  unsigned long long seed = 1;
  double duration = 0.0;
  double imu_noise_scale = 1.0;
  double relin = 0.1;
  double integration_sigma = 1e-4;
  bool batch_check = false, quiet = false;
  std::string estimator = "graph";
  std::map<std::string, std::string> settings;
};

[[noreturn]] void usageError(const std::string& msg) {
  std::cerr << "offline_run: " << msg << "\n(see --help)\n";
  std::exit(2);
}

double toDouble(const std::string& flag, const char* v) {
  char* end = nullptr;
  const double x = std::strtod(v, &end);
  if (end == v || *end != '\0' || !std::isfinite(x)) usageError(flag + " needs a number, got '" + v + "'");
  return x;
}

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string f = argv[i];
    auto val = [&]() -> const char* {
      if (i + 1 >= argc) usageError(f + " needs a value");
      return argv[++i];
    };
    if (f == "-h" || f == "--help") {
      std::cout << kUsage;
      std::exit(0);
    } else if (f == "--data") a.data = val();
    else if (f == "--out") a.out = val();
    else if (f == "--num-bs") {
      const double k = toDouble(f, val());
      if (k != std::floor(k) || k < 1 || k > 1000) usageError("--num-bs must be a positive integer");
      a.num_bs = int(k);
    } else if (f == "--bs-file") a.bs_file = val();
    else if (f == "--range-sigma") {
      a.sigma = toDouble(f, val());
      if (!(a.sigma > 0)) usageError("--range-sigma must be positive");
    } else if (f == "--seed") {
      const double s = toDouble(f, val());
      if (s < 0 || s != std::floor(s)) usageError("--seed must be a non-negative integer");
      a.seed = (unsigned long long)s;
    } else if (f == "--scenario") a.scenario = val();
    else if (f == "--mode") {
      a.mode = val();
      if (a.mode != "paper" && a.mode != "refined") usageError("--mode must be paper or refined");
    } else if (f == "--duration") a.duration = toDouble(f, val());
    else if (f == "--imu-noise-scale") a.imu_noise_scale = toDouble(f, val());
    else if (f == "--relin-threshold") a.relin = toDouble(f, val());
    else if (f == "--integration-sigma") a.integration_sigma = toDouble(f, val());
    else if (f == "--estimator") {
      a.estimator = val();
      if (a.estimator != "graph" && a.estimator != "pf" && a.estimator != "eskf" && a.estimator != "multilateration" &&
          a.estimator != "gtsam")
        usageError("--estimator must be graph, pf, eskf, multilateration or gtsam");
    } else if (f == "--set") {
      const std::string kv = val();
      const auto eq = kv.find('=');
      if (eq == std::string::npos || eq == 0) usageError("--set needs KEY=VALUE, got '" + kv + "'");
      a.settings[kv.substr(0, eq)] = kv.substr(eq + 1);
    } else if (f == "--batch-check") a.batch_check = true;
    else if (f == "--quiet") a.quiet = true;
    else usageError("unknown option '" + f + "'");
  }
  if (a.out.empty()) usageError("--out DIR is required");
  if (!a.settings.empty() && (a.estimator == "graph" || a.estimator == "gtsam"))
    usageError("--set applies to the baselines (pf, eskf, multilateration); the graph has its own options");
  if (a.batch_check && a.estimator != "graph") usageError("--batch-check applies to --estimator graph only");
  return a;
}

struct Stats {
  double mean = 0, median = 0, p95 = 0, max = 0, total_s = 0;
};
Stats stats(std::vector<double> v) {
  Stats s;
  if (v.empty()) return s;
  s.total_s = std::accumulate(v.begin(), v.end(), 0.0) / 1000.0;
  s.mean = s.total_s * 1000.0 / v.size();
  std::sort(v.begin(), v.end());
  s.median = v[v.size() / 2];
  s.p95 = v[std::min(v.size() - 1, size_t(0.95 * v.size()))];
  s.max = v.back();
  return s;
}

std::string vec3json(const Vec3& v) {
  std::ostringstream os;
  os << std::setprecision(9) << "[" << v.x() << ", " << v.y() << ", " << v.z() << "]";
  return os.str();
}


std::string num(double x) {
  if (!std::isfinite(x)) return "null";
  std::ostringstream os;
  os << std::setprecision(9) << x;
  return os.str();
}

// The evaluation issue's metrics of one trajectory (docs/evaluation.md): unaligned, nearest ground truth in 20 ms.
std::string evaluationJson(const Trajectory& est, const Trajectory& gt, bool has_orientation) {
  if (est.empty()) return "null";
  eval::EvaluationOptions eo;
  const auto r = eval::evaluateTrajectory(est, gt, eo);
  auto rot = [&](double x) { return has_orientation ? num(x) : std::string("null"); };
  std::ostringstream js;
  js << "{\"ate_m\": " << num(r.position.ate_rmse_m) << ", \"rmse_xyz_m\": " << vec3json(r.position.rmse_xyz_m)
     << ", \"max_m\": " << num(r.position.max_m) << ", \"rot_rmse_deg\": " << rot(r.rotation.rmse_deg)
     << ", \"rpe_consecutive\": {\"trans_m\": " << num(r.rpe_consecutive.rmse_trans_m)
     << ", \"rot_deg\": " << rot(r.rpe_consecutive.rmse_rot_deg) << ", \"count\": " << r.rpe_consecutive.count
     << "}, \"rpe_1s\": {\"trans_m\": " << num(r.rpe_delta.rmse_trans_m) << ", \"rot_deg\": "
     << rot(r.rpe_delta.rmse_rot_deg) << ", \"count\": " << r.rpe_delta.count << "}, \"count\": " << r.count << "}";
  return js.str();
}

struct Usage {
  double cpu_s = 0.0;
  long max_rss_kb = 0;
};
Usage usage(int who) {
  rusage ru{};
  getrusage(who, &ru);
  Usage u;
  u.cpu_s = ru.ru_utime.tv_sec + ru.ru_utime.tv_usec * 1e-6 + ru.ru_stime.tv_sec + ru.ru_stime.tv_usec * 1e-6;
  u.max_rss_kb = ru.ru_maxrss;
  return u;
}

std::string mapJson(const std::map<std::string, double>& m) {
  std::ostringstream js;
  js << "{";
  bool first = true;
  for (const auto& kv : m) {
    js << (first ? "" : ", ") << "\"" << kv.first << "\": " << num(kv.second);
    first = false;
  }
  js << "}";
  return js.str();
}

// Everything an estimator run reports, in offline_run's metrics.json layout (the graph's keys, for any estimator).
struct RunReport {
  std::string estimator;
  Trajectory trajectory, online;
  std::vector<double> update_ms;
  std::map<std::string, size_t> rejected;
  std::map<std::string, double> diagnostics;
  bool has_orientation = true;
  size_t num_nodes = 0, num_range_factors = 0;
  Usage use;
  std::string extra;  // more "key": value pairs (with leading ",\n  ")
};

void writeReport(const Args& a, const std::string& data_desc, const Trajectory& gt, const RunReport& r) {
  writeTum(a.out + "/smoothed_tum.txt", r.trajectory);
  writeTum(a.out + "/online_tum.txt", r.online);
  eval::AssociationOptions ao;
  eval::PositionErrors es, eo;
  if (!r.trajectory.empty()) es = eval::positionErrors(eval::associate(r.trajectory, gt, ao));
  if (!r.online.empty()) eo = eval::positionErrors(eval::associate(r.online, gt, ao));
  const Stats st = stats(r.update_ms);
  std::ostringstream js;
  js << std::setprecision(9) << "{\n";
  js << "  \"estimator\": \"" << r.estimator << "\",\n";
  js << "  \"data\": \"" << data_desc << "\",\n  \"bs_file\": \"" << a.bs_file << "\",\n  \"num_bs\": " << a.num_bs
     << ",\n  \"range_sigma_m\": " << a.sigma
     << ",\n  \"seed\": " << a.seed << ",\n";
  js << "  \"range_source\": \"" << (a.scenario.empty() ? std::string("gaussian") : a.scenario + "/" + a.mode)
     << "\",\n";
  js << "  \"num_nodes\": " << r.num_nodes << ",\n  \"num_range_factors\": " << r.num_range_factors << ",\n";
  // An estimator that produced nothing beyond the given initial state (e.g. multilateration with too few BSs)
  // has no ATE: null, not the zero error of the initial state.
  const bool no_estimate = r.online.empty();
  js << "  \"ate_smoothed_m\": " << num(no_estimate ? NAN : es.ate_rmse_m) << ",\n  \"ate_online_m\": "
     << num(r.online.empty() ? NAN : eo.ate_rmse_m) << ",\n";
  js << "  \"rmse_xyz_smoothed_m\": " << vec3json(es.rmse_xyz_m) << ",\n  \"rmse_xyz_online_m\": "
     << vec3json(eo.rmse_xyz_m) << ",\n";
  js << "  \"max_error_smoothed_m\": " << num(es.max_m) << ",\n";
  js << "  \"timing_ms\": {\"mean\": " << st.mean << ", \"median\": " << st.median << ", \"p95\": " << st.p95
     << ", \"max\": " << st.max << "},\n  \"timing_total_s\": " << st.total_s << ",\n";
  js << "  \"reeliminated_groups\": {\"mean\": 0, \"median\": 0, \"max\": 0},\n  \"relinearized_variables\": "
        "{\"mean\": 0, \"max\": 0},\n";
  js << "  \"final_refinement\": {\"iterations\": 0, \"time_ms\": 0},\n";
  js << "  \"updates_damped\": 0,\n  \"updates_failed\": 0,\n";
  js << "  \"rejected_inputs\": {";
  bool first = true;
  for (const auto& kv : r.rejected) {
    js << (first ? "" : ", ") << "\"" << kv.first << "\": " << kv.second;
    first = false;
  }
  js << "},\n  \"has_orientation\": " << (r.has_orientation ? "true" : "false") << ",\n";
  js << "  \"evaluation\": " << evaluationJson(no_estimate ? Trajectory{} : r.trajectory, gt, r.has_orientation) << ",\n";
  js << "  \"evaluation_online\": " << evaluationJson(r.online, gt, r.has_orientation) << ",\n";
  js << "  \"diagnostics\": " << mapJson(r.diagnostics) << ",\n";
  js << "  \"cpu_s\": " << num(r.use.cpu_s) << ",\n  \"max_rss_kb\": " << r.use.max_rss_kb << r.extra << "\n}\n";
  std::ofstream f(a.out + "/metrics.json");
  f << js.str();
  std::ofstream t(a.out + "/timing.json");
  t << std::setprecision(6) << "{\"per_update_ms\": [";
  for (size_t i = 0; i < r.update_ms.size(); ++i) t << (i ? ", " : "") << r.update_ms[i];
  t << "], \"mean_ms\": " << st.mean << ", \"median_ms\": " << st.median << ", \"p95_ms\": " << st.p95
    << ", \"max_ms\": " << st.max << ", \"total_s\": " << st.total_s << "}\n";
  if (!f || !t) throw std::runtime_error("cannot write the results into " + a.out);
  if (!a.quiet) {
    std::printf("%s: %zu updates\n", r.estimator.c_str(), r.update_ms.size());
    std::printf("ATE %.4f m  (E_x %.4f  E_y %.4f  E_z %.4f)\n", es.ate_rmse_m, es.rmse_xyz_m.x(), es.rmse_xyz_m.y(),
                es.rmse_xyz_m.z());
    std::printf("ATE online %.4f m\n", eo.ate_rmse_m);
    std::printf("update time: mean %.3f ms, median %.3f ms, p95 %.3f ms, max %.3f ms, total %.3f s\n", st.mean,
                st.median, st.p95, st.max, st.total_s);
    size_t rej = 0;
    for (const auto& kv : r.rejected) rej += kv.second;
    std::printf("rejected inputs / faults: %zu; results in %s\n", rej, a.out.c_str());
  }
}

std::string readFile(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error("cannot read " + path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// GTSAM iSAM2 (tools/gtsam_isam2.py) on the problem the graph run just dumped into OUT/problem.
RunReport runGtsam(const Args& a, const std::map<std::string, size_t>& rejected) {
  const std::string py = std::string(TIL_SOURCE_DIR) + "/.venv/bin/python";
  if (!fs::exists(py)) throw std::runtime_error("--estimator gtsam needs " + py + " (scripts/install_deps creates it)");
  RunReport r;
  r.estimator = "gtsam";
  r.rejected = rejected;
  std::string fact, timing;
  int rc = 0;
  const Usage before = usage(RUSAGE_CHILDREN);
  for (const std::string f : {"CHOLESKY", "QR"}) {
    const std::string cmd = "'" + py + "' '" + std::string(TIL_SOURCE_DIR) + "/tools/gtsam_isam2.py' '" + a.out +
                            "/problem' --out '" + a.out + "/gtsam' --factorization " + f + " --quiet";
    rc = std::system(cmd.c_str());
    fact = f;
    if (WIFEXITED(rc) && WEXITSTATUS(rc) == 0) break;
    if (!(WIFEXITED(rc) && WEXITSTATUS(rc) == 3)) throw std::runtime_error("gtsam_isam2.py failed: " + cmd);
    if (!a.quiet) std::cerr << "offline_run: GTSAM iSAM2 with " << f << " threw; trying the next factorisation\n";
  }
  const Usage after = usage(RUSAGE_CHILDREN);
  r.use.cpu_s = after.cpu_s - before.cpu_s;
  r.use.max_rss_kb = after.max_rss_kb;
  r.trajectory = readTrajectory(a.out + "/gtsam/estimate_tum.txt");
  r.online = readTrajectory(a.out + "/gtsam/online_tum.txt");
  timing = readFile(a.out + "/gtsam/timing.json");
  // The list of per-update times (a plain scan: std::regex recurses per character and overflows the stack on
  // a list of thousands of numbers).
  const size_t key = timing.find("\"per_update_ms\"");
  const size_t open = key == std::string::npos ? key : timing.find('[', key);
  const size_t close = open == std::string::npos ? open : timing.find(']', open);
  if (close != std::string::npos) {
    std::stringstream ss(timing.substr(open + 1, close - open - 1));
    std::string tok;
    while (std::getline(ss, tok, ','))
      if (tok.find_first_not_of(" \n\t") != std::string::npos) r.update_ms.push_back(std::stod(tok));
  }
  const bool failed = timing.find("\"failed\": true") != std::string::npos;
  r.num_nodes = r.trajectory.size();
  r.diagnostics["failed"] = failed ? 1.0 : 0.0;
  r.diagnostics["cholesky_threw"] = fact == "QR" ? 1.0 : 0.0;
  r.extra = ",\n  \"gtsam_factorization\": \"" + fact + "\"";
  return r;
}
}  // namespace

int main(int argc, char** argv) {
  Args a = parse(argc, argv);
  try {
    fs::create_directories(a.out);
    {
      std::ofstream probe(a.out + "/.write_test");
      if (!probe) throw std::runtime_error("output directory " + a.out + " is not writable");
    }
    fs::remove(a.out + "/.write_test");
    Dataset data;
    std::string data_desc;
    if (a.data.empty()) {
      synthetic::FlightOptions fo;
      fo.seed = a.seed;
      if (!(a.imu_noise_scale > 0.0) || !std::isfinite(a.imu_noise_scale))
        throw std::invalid_argument("--imu-noise-scale must be positive and finite");
      fo.noise.gyro_noise_density *= a.imu_noise_scale;
      fo.noise.acc_noise_density *= a.imu_noise_scale;
      fo.noise.gyro_random_walk *= a.imu_noise_scale;
      fo.noise.acc_random_walk *= a.imu_noise_scale;
      const auto flight = synthetic::generateFlight(fo);
      synthetic::writeFlight(a.out + "/data", flight);
      data = flight.dataset;
      data_desc = "synthetic flight (seed " + std::to_string(a.seed) + ", " + a.out + "/data)";
    } else {
      if (a.imu_noise_scale != 1.0) throw std::invalid_argument("--imu-noise-scale applies to the synthetic flight only");
      data = loadDataset(a.data);
      data_desc = a.data;
    }
    pipeline::OfflineOptions opt;
    opt.stations = loadStations(a.bs_file, a.num_bs);
    a.num_bs = int(opt.stations.size());
    opt.duration_s = a.duration;
    opt.batch_check = a.batch_check;
    opt.record_problem = true;
    opt.estimator.smoother.relinearize_threshold = a.relin;
    opt.estimator.imu.integration_sigma = a.integration_sigma;
    size_t warnings = 0;
    auto warn = [&](const std::string& m) {
      ++warnings;
      std::cerr << "warning: " << m << "\n";
    };
    if (!a.quiet)
      std::cerr << "offline_run: " << data_desc << ", " << a.num_bs << " BSs, range sigma " << a.sigma << " m, seed "
                << a.seed << "\n";
    const pipeline::RangeSource source =
        a.scenario.empty() ? pipeline::gaussianRangeSource(a.sigma, a.seed)
                           : pipeline::toaRangeSource(std::string(TIL_SOURCE_DIR) + "/config/scenarios", a.scenario,
                                                      a.mode, a.seed);
    if (a.estimator != "graph" && a.estimator != "gtsam") {
      auto est = pipeline::makeStreamEstimator(a.estimator, opt, a.settings, a.seed);
      est->setWarningHandler(warn);
      const auto sr = pipeline::runOfflineWith(data, opt, source, *est);
      RunReport r;
      r.estimator = a.estimator;
      r.trajectory = sr.trajectory;
      r.online = sr.online;
      r.update_ms = sr.update_ms;
      r.rejected = sr.rejected;
      r.diagnostics = sr.diagnostics;
      r.has_orientation = sr.has_orientation;
      r.num_nodes = sr.online.size();
      for (const auto& rm : sr.ranges) r.num_range_factors += rm.detected && std::isfinite(rm.range_m);
      r.use = usage(RUSAGE_SELF);
      writeReport(a, data_desc, data.groundtruth, r);
      return 0;
    }
    const auto res = pipeline::runOffline(data, opt, source, warn,
                                          [&](const pipeline::Estimator& est) {
                                            pipeline::writeProblem(a.out + "/problem", est);
                                          });
    writeTum(a.out + "/smoothed_tum.txt", res.smoothed);
    writeTum(a.out + "/online_tum.txt", res.online);

    eval::AssociationOptions ao;  // nearest ground-truth pose within 20 ms, as the paper
    const auto es = eval::positionErrors(eval::associate(res.smoothed, data.groundtruth, ao));
    const auto eo = eval::positionErrors(eval::associate(res.online, data.groundtruth, ao));
    const Stats st = stats(res.update_ms);

    std::ostringstream js;
    js << std::setprecision(9) << "{\n";
    js << "  \"data\": \"" << data_desc << "\",\n  \"bs_file\": \"" << a.bs_file << "\",\n  \"num_bs\": " << a.num_bs
       << ",\n  \"range_sigma_m\": " << a.sigma
       << ",\n  \"seed\": " << a.seed << ",\n";
    js << "  \"range_source\": \"" << (a.scenario.empty() ? std::string("gaussian") : a.scenario + "/" + a.mode)
       << "\",\n";
    js << "  \"num_nodes\": " << res.num_nodes << ",\n  \"num_range_factors\": " << res.num_range_factors << ",\n";
    js << "  \"ate_smoothed_m\": " << es.ate_rmse_m << ",\n  \"ate_online_m\": " << eo.ate_rmse_m << ",\n";
    js << "  \"rmse_xyz_smoothed_m\": " << vec3json(es.rmse_xyz_m) << ",\n  \"rmse_xyz_online_m\": "
       << vec3json(eo.rmse_xyz_m) << ",\n";
    js << "  \"max_error_smoothed_m\": " << es.max_m << ",\n";
    js << "  \"timing_ms\": {\"mean\": " << st.mean << ", \"median\": " << st.median << ", \"p95\": " << st.p95
       << ", \"max\": " << st.max << "},\n  \"timing_total_s\": " << st.total_s << ",\n";
    {
      std::vector<double> g(res.update_groups.begin(), res.update_groups.end());
      std::vector<double> r(res.update_relinearized.begin(), res.update_relinearized.end());
      const Stats sg = stats(g), sr = stats(r);
      js << "  \"reeliminated_groups\": {\"mean\": " << sg.mean << ", \"median\": " << sg.median
         << ", \"max\": " << sg.max << "},\n  \"relinearized_variables\": {\"mean\": " << sr.mean
         << ", \"max\": " << sr.max << "},\n";
    }
    js << "  \"final_refinement\": {\"iterations\": " << res.refine_iterations << ", \"time_ms\": " << res.refine_ms
       << "},\n";
    js << "  \"updates_damped\": " << res.damped_updates << ",\n  \"updates_failed\": " << res.failed_updates << ",\n";
    js << "  \"rejected_inputs\": {";
    bool first = true;
    for (const auto& kv : res.rejected) {
      js << (first ? "" : ", ") << "\"" << kv.first << "\": " << kv.second;
      first = false;
    }
    js << "}";
    if (res.batch_ran) {
      const auto eb = eval::positionErrors(eval::associate(res.batch, data.groundtruth, ao));
      js << ",\n  \"batch_check\": {\"status\": \"" << res.batch_status << "\", \"pos_rms_diff_m\": "
         << res.batch_pos_rms_diff_m << ", \"rot_rms_diff_deg\": " << res.batch_rot_rms_diff_deg
         << ", \"ate_batch_m\": " << eb.ate_rmse_m << "}";
    }
    {
      const Usage u = usage(RUSAGE_SELF);
      js << ",\n  \"estimator\": \"graph\",\n  \"has_orientation\": true,\n  \"evaluation\": "
         << evaluationJson(res.smoothed, data.groundtruth, true) << ",\n  \"evaluation_online\": "
         << evaluationJson(res.online, data.groundtruth, true) << ",\n  \"cpu_s\": " << num(u.cpu_s)
         << ",\n  \"max_rss_kb\": " << u.max_rss_kb;
    }
    js << "\n}\n";
    {
      std::ofstream f(a.out + "/metrics.json");
      f << js.str();
      std::ofstream t(a.out + "/timing.json");
      t << std::setprecision(6) << "{\"per_update_ms\": [";
      for (size_t i = 0; i < res.update_ms.size(); ++i) t << (i ? ", " : "") << res.update_ms[i];
      t << "], \"mean_ms\": " << st.mean << ", \"median_ms\": " << st.median << ", \"p95_ms\": " << st.p95
        << ", \"max_ms\": " << st.max << ", \"total_s\": " << st.total_s << "}\n";
      if (!f || !t) throw std::runtime_error("cannot write the results into " + a.out);
    }
    if (a.estimator == "gtsam") {
      writeReport(a, data_desc, data.groundtruth, runGtsam(a, res.rejected));
      return 0;
    }
    if (!a.quiet) {
      std::printf("nodes %zu, range factors %zu\n", res.num_nodes, res.num_range_factors);
      std::printf("ATE smoothed %.4f m  (E_x %.4f  E_y %.4f  E_z %.4f)\n", es.ate_rmse_m, es.rmse_xyz_m.x(),
                  es.rmse_xyz_m.y(), es.rmse_xyz_m.z());
      std::printf("ATE online   %.4f m  (E_x %.4f  E_y %.4f  E_z %.4f)\n", eo.ate_rmse_m, eo.rmse_xyz_m.x(),
                  eo.rmse_xyz_m.y(), eo.rmse_xyz_m.z());
      std::printf("update time: mean %.3f ms, median %.3f ms, p95 %.3f ms, max %.3f ms, total %.3f s\n", st.mean,
                  st.median, st.p95, st.max, st.total_s);
      if (res.batch_ran)
        std::printf("batch check (%s): position RMS diff %.2e m, rotation RMS diff %.2e deg\n", res.batch_status.c_str(),
                    res.batch_pos_rms_diff_m, res.batch_rot_rms_diff_deg);
      size_t rej = 0;
      for (const auto& kv : res.rejected) rej += kv.second;
      std::printf("rejected inputs: %zu; results in %s\n", rej, a.out.c_str());
    }
  } catch (const std::exception& e) {
    std::cerr << "offline_run: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
