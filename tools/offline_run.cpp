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
#include "toa_imu_localization/pipeline/offline_run.h"

using namespace til;
namespace fs = std::filesystem;

namespace {

const char* kUsage = R"(Usage: scripts/offline_run [options] --out DIR

Runs the factor-graph estimator (IMU preintegration + TOA ranges, incremental smoother) on a flight and writes
  DIR/metrics.json      ATE (unaligned) and per-axis RMSE of the smoothed and online trajectories, timings,
                        rejected inputs
  DIR/smoothed_tum.txt  final estimate of every node (TUM: t x y z qx qy qz qw)
  DIR/online_tum.txt    newest node right after each update
  DIR/timing.json       per-update time [ms]
  DIR/problem/          the exact problem for other solvers (docs/problem_format.md)

Options:
  --data DIR          EuRoC ASL folder (mav0/ layout, or the flat imu0.csv + groundtruth files); default: the
                      embedded synthetic flight (generated with --seed into DIR/data)
  --num-bs K          base stations BS1..BSK of the paper, 1..5 (default 5)
  --range-sigma S     Gaussian range noise [m] (default 0.18)
  --seed N            seed of the range noise (and of the synthetic flight) (default 1)
  --scenario NAME     5G NR TOA ranges from the signal layer instead of Gaussian noise: quadriga_industrial_los,
                      3gpp_38901_indoor_los or mmmagic_indoor_los (config/scenarios/NAME.yaml)
  --mode paper|refined  TOA detector with --scenario (default paper)
  --duration S        use only the first S seconds of the flight (default: all)
  --relin-threshold X relinearisation threshold of the smoother (default 0.1)
  --integration-sigma X  IMU integration uncertainty density (default 1e-4)
  --batch-check       also solve the final graph with batch Levenberg-Marquardt and report the difference
  --quiet             no progress output
  -h, --help          this text
)";

struct Args {
  std::string data, out, scenario, mode = "paper";
  int num_bs = 5;
  double sigma = 0.18;
  unsigned long long seed = 1;
  double duration = 0.0;
  double relin = 0.1;
  double integration_sigma = 1e-4;
  bool batch_check = false, quiet = false;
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
      if (k != std::floor(k) || k < 1 || k > 5) usageError("--num-bs must be an integer in 1..5");
      a.num_bs = int(k);
    } else if (f == "--range-sigma") {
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
    else if (f == "--relin-threshold") a.relin = toDouble(f, val());
    else if (f == "--integration-sigma") a.integration_sigma = toDouble(f, val());
    else if (f == "--batch-check") a.batch_check = true;
    else if (f == "--quiet") a.quiet = true;
    else usageError("unknown option '" + f + "'");
  }
  if (a.out.empty()) usageError("--out DIR is required");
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

}  // namespace

int main(int argc, char** argv) {
  const Args a = parse(argc, argv);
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
      const auto flight = synthetic::generateFlight(fo);
      synthetic::writeFlight(a.out + "/data", flight);
      data = flight.dataset;
      data_desc = "synthetic flight (seed " + std::to_string(a.seed) + ", " + a.out + "/data)";
    } else {
      data = loadDataset(a.data);
      data_desc = a.data;
    }
    pipeline::OfflineOptions opt;
    opt.num_bs = a.num_bs;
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
    const auto res = pipeline::runOffline(data, opt, source, warn,
                                          [&](const pipeline::Estimator& est) {
                                            pipeline::writeProblem(a.out + "/problem", est, opt, est.smoothed().front());
                                          });
    writeTum(a.out + "/smoothed_tum.txt", res.smoothed);
    writeTum(a.out + "/online_tum.txt", res.online);

    eval::AssociationOptions ao;  // nearest ground-truth pose within 20 ms, as the paper
    const auto es = eval::positionErrors(eval::associate(res.smoothed, data.groundtruth, ao));
    const auto eo = eval::positionErrors(eval::associate(res.online, data.groundtruth, ao));
    const Stats st = stats(res.update_ms);

    std::ostringstream js;
    js << std::setprecision(9) << "{\n";
    js << "  \"data\": \"" << data_desc << "\",\n  \"num_bs\": " << a.num_bs << ",\n  \"range_sigma_m\": " << a.sigma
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
