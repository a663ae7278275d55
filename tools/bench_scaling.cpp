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
}  // namespace

int main(int argc, char** argv) {
  double duration = 3600, sigma = 0.18;
  int num_bs = 0;  // 0: all stations of bs_file
  unsigned long long seed = 1;
  std::string out, bs_file = TIL_DEFAULT_BS_FILE;
  for (int i = 1; i < argc; ++i) {
    const std::string f = argv[i];
    auto val = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::cerr << "bench_scaling: " << f << " needs a value\n";
        std::exit(2);
      }
      return argv[++i];
    };
    if (f == "-h" || f == "--help") {
      std::cout << kUsage;
      return 0;
    } else if (f == "--duration") duration = std::atof(val().c_str());
    else if (f == "--num-bs") num_bs = std::atoi(val().c_str());
    else if (f == "--bs-file") bs_file = val();
    else if (f == "--range-sigma") sigma = std::atof(val().c_str());
    else if (f == "--seed") seed = std::strtoull(val().c_str(), nullptr, 10);
    else if (f == "--out") out = val();
    else {
      std::cerr << "bench_scaling: unknown option '" << f << "' (see --help)\n";
      return 2;
    }
  }
  if (!(duration >= 20) || num_bs < 0 || !(sigma > 0)) {
    std::cerr << "bench_scaling: need --duration >= 20, --num-bs >= 1, --range-sigma > 0\n";
    return 2;
  }
  pipeline::OfflineOptions opt;
  try {
    opt.stations = loadStations(bs_file, num_bs);
  } catch (const std::exception& e) {
    std::cerr << "bench_scaling: " << e.what() << "\n";
    return 2;
  }
  num_bs = int(opt.stations.size());
  synthetic::FlightOptions fo;
  fo.duration_s = duration;
  fo.seed = seed;
  const auto flight = synthetic::generateFlight(fo);
  const auto res = pipeline::runOffline(flight.dataset, opt, pipeline::gaussianRangeSource(sigma, seed));
  const auto& t = res.update_ms;
  const size_t n = t.size(), tenth = std::max<size_t>(1, n / 10);
  const std::vector<double> first(t.begin(), t.begin() + tenth), last(t.end() - tenth, t.end());
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  const double peak_mb = ru.ru_maxrss / 1024.0;
  const auto e = eval::positionErrors(eval::associate(res.smoothed, flight.dataset.groundtruth));
  const double ratio = median(last) / median(first);
  std::printf("bench_scaling: synthetic flight %.0f s, %zu nodes, %d BSs, sigma %.2f m\n", duration, res.num_nodes,
              num_bs, sigma);
  std::printf("first 10%% of updates: median %.3f ms, p95 %.3f ms, max %.3f ms\n", median(first), pct(first, 0.95),
              pct(first, 1.0));
  std::printf("last  10%% of updates: median %.3f ms, p95 %.3f ms, max %.3f ms\n", median(last), pct(last, 0.95),
              pct(last, 1.0));
  {
    std::vector<double> gf(res.update_groups.begin(), res.update_groups.begin() + tenth),
        gl(res.update_groups.end() - tenth, res.update_groups.end());
    std::vector<double> rf(res.update_relinearized.begin(), res.update_relinearized.begin() + tenth),
        rl(res.update_relinearized.end() - tenth, res.update_relinearized.end());
    std::printf("groups re-eliminated per update: first 10%% median %.0f p95 %.0f max %.0f; last 10%% median %.0f p95 %.0f max %.0f\n",
                median(gf), pct(gf, 0.95), pct(gf, 1.0), median(gl), pct(gl, 0.95), pct(gl, 1.0));
    std::vector<double> bf(res.update_backsubstituted.begin(), res.update_backsubstituted.begin() + tenth),
        bl(res.update_backsubstituted.end() - tenth, res.update_backsubstituted.end());
    std::printf("groups back-substituted per update: first 10%% median %.0f p95 %.0f max %.0f; last 10%% median %.0f p95 %.0f max %.0f\n",
                median(bf), pct(bf, 0.95), pct(bf, 1.0), median(bl), pct(bl, 0.95), pct(bl, 1.0));
    std::printf("variables relinearised per update: first 10%% p95 %.0f max %.0f; last 10%% p95 %.0f max %.0f\n",
                pct(rf, 0.95), pct(rf, 1.0), pct(rl, 0.95), pct(rl, 1.0));
  }
  std::printf("median ratio last/first: %.3f (target <= 1.5)\n", ratio);
  std::printf("peak memory (max RSS, whole process incl. the generated flight): %.1f MB (target <= 1024)\n", peak_mb);
  std::printf("ATE smoothed %.4f m, final refinement %.1f ms (%d iterations)\n", e.ate_rmse_m, res.refine_ms,
              res.refine_iterations);
  if (!out.empty()) {
    try {
      writeJsonFile(out, Json{{"duration_s", duration},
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
