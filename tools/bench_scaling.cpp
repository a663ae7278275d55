// bench_scaling: does the cost of an update grow with the trajectory? Runs the estimator on a long synthetic
// flight (default 1 hour = 36,000 nodes) and prints the per-update time over the first and last 10 % of the nodes,
// their ratio, and the process's peak memory. See --help.
#include <sys/resource.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <string>

#include "toa_imu_localization/sim/synthetic.h"
#include "toa_imu_localization/eval/metrics.h"
#include "toa_imu_localization/io/json_io.h"
#include "toa_imu_localization/experiment/offline_run.h"

using namespace til;

namespace {
const char* kUsage = R"(Usage: scripts/bench_scaling [--duration S] [--bs-file FILE] [--num-bs K] [--range-sigma S] [--seed N] [--out FILE.json]

Runs the estimator on a synthetic flight of S seconds (default 3600: 36,000 nodes at 10 Hz) with Gaussian ranges
(default sigma 0.18 m; the first K base stations of --bs-file, default all of config/base_stations.yaml) and prints: median / p95 / max per-update time over the first and the last 10 % of
the updates, the ratio last / first of the medians, the peak resident memory (getrusage ru_maxrss) and the ATE.
)";

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}
double pct(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, size_t(q * v.size()))];
}
struct Args {
  double duration = 3600, sigma = 0.18;
  int num_bs = 0;  // 0: all stations of bs_file
  unsigned long long seed = 1;
  std::string out, bs_file = TIL_DEFAULT_BS_FILE;
};

[[noreturn]] void usageError(const std::string& msg) {
  std::cerr << "bench_scaling: " << msg << "\n";
  std::exit(2);
}

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string f = argv[i];
    auto val = [&]() -> std::string {
      if (i + 1 >= argc) usageError(f + " needs a value");
      return argv[++i];
    };
    if (f == "-h" || f == "--help") {
      std::cout << kUsage;
      std::exit(0);
    } else if (f == "--duration") a.duration = std::atof(val().c_str());
    else if (f == "--num-bs") a.num_bs = std::atoi(val().c_str());
    else if (f == "--bs-file") a.bs_file = val();
    else if (f == "--range-sigma") a.sigma = std::atof(val().c_str());
    else if (f == "--seed") a.seed = std::strtoull(val().c_str(), nullptr, 10);
    else if (f == "--out") a.out = val();
    else usageError("unknown option '" + f + "' (see --help)");
  }
  if (!(a.duration >= 20) || a.num_bs < 0 || !(a.sigma > 0))
    usageError("need --duration >= 20, --num-bs >= 1, --range-sigma > 0");
  return a;
}

// The first and the last tenth of a per-update series: median, p95 and maximum.
void printTenths(const char* what, const std::vector<double>& v, size_t tenth, bool with_median = true) {
  const std::vector<double> f(v.begin(), v.begin() + tenth), l(v.end() - tenth, v.end());
  if (with_median)
    std::printf("%s: first 10%% median %.0f p95 %.0f max %.0f; last 10%% median %.0f p95 %.0f max %.0f\n", what,
                median(f), pct(f, 0.95), pct(f, 1.0), median(l), pct(l, 0.95), pct(l, 1.0));
  else
    std::printf("%s: first 10%% p95 %.0f max %.0f; last 10%% p95 %.0f max %.0f\n", what, pct(f, 0.95), pct(f, 1.0),
                pct(l, 0.95), pct(l, 1.0));
}

}  // namespace

int main(int argc, char** argv) {
  const Args a = parse(argc, argv);
  pipeline::OfflineOptions opt;
  try {
    opt.stations = loadStations(a.bs_file, a.num_bs);
  } catch (const std::exception& e) {
    usageError(e.what());
  }
  const int num_bs = int(opt.stations.size());
  synthetic::FlightOptions fo;
  fo.duration_s = a.duration;
  fo.seed = a.seed;
  const auto flight = synthetic::generateFlight(fo);
  const auto res = pipeline::runOffline(flight.dataset, opt, pipeline::gaussianRangeSource(a.sigma, a.seed));
  const auto& t = res.update_ms;
  const size_t n = t.size(), tenth = std::max<size_t>(1, n / 10);
  const std::vector<double> first(t.begin(), t.begin() + tenth), last(t.end() - tenth, t.end());
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  const double peak_mb = ru.ru_maxrss / 1024.0;
  const auto e = eval::positionErrors(eval::associate(res.smoothed, flight.dataset.groundtruth));
  const double ratio = median(last) / median(first);
  std::printf("bench_scaling: synthetic flight %.0f s, %zu nodes, %d BSs, sigma %.2f m\n", a.duration, res.num_nodes,
              num_bs, a.sigma);
  std::printf("first 10%% of updates: median %.3f ms, p95 %.3f ms, max %.3f ms\n", median(first), pct(first, 0.95),
              pct(first, 1.0));
  std::printf("last  10%% of updates: median %.3f ms, p95 %.3f ms, max %.3f ms\n", median(last), pct(last, 0.95),
              pct(last, 1.0));
  printTenths("groups re-eliminated per update", {res.update_groups.begin(), res.update_groups.end()}, tenth);
  printTenths("groups back-substituted per update",
              {res.update_backsubstituted.begin(), res.update_backsubstituted.end()}, tenth);
  printTenths("variables relinearised per update", {res.update_relinearized.begin(), res.update_relinearized.end()},
              tenth, false);
  std::printf("median ratio last/first: %.3f (target <= 1.5)\n", ratio);
  std::printf("peak memory (max RSS, whole process incl. the generated flight): %.1f MB (target <= 1024)\n", peak_mb);
  std::printf("ATE smoothed %.4f m, final refinement %.1f ms (%d iterations)\n", e.ate_rmse_m, res.refine_ms,
              res.refine_iterations);
  if (!a.out.empty()) {
    try {
      writeJsonFile(a.out, Json{{"duration_s", a.duration},
                              {"num_nodes", res.num_nodes},
                              {"first_median_ms", median(first)},
                              {"last_median_ms", median(last)},
                              {"median_ratio", jsonNumber(ratio)},
                              {"first_max_ms", pct(first, 1.0)},
                              {"last_max_ms", pct(last, 1.0)},
                              {"peak_rss_mb", peak_mb},
                              {"ate_smoothed_m", jsonNumber(e.ate_rmse_m)}});
    } catch (const std::exception& ex) {
      std::cerr << "bench_scaling: " << ex.what() << "\n";
      return 1;
    }
  }
  return 0;
}
