// bench_scaling: does the cost of an update, or the memory, grow with the flight? Runs the estimator through the
// input path on a long synthetic flight generated as it is consumed (default 1 hour = 36,000 nodes), either as the
// full smoother or in the bounded mode, and prints the per-update time over the first and last 10 % of the
// updates, their ratio, the resident memory and the ATE. See --help.
#include <sys/resource.h>

#include <algorithm>
#include <climits>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <fstream>
#include <iostream>
#include <random>
#include <string>
#include <unistd.h>

#include "toa_imu_localization/estimation/stream_estimators.h"
#include "toa_imu_localization/experiment/offline_run.h"
#include "toa_imu_localization/experiment/tool_args.h"
#include "toa_imu_localization/input/input_sequencer.h"
#include "toa_imu_localization/io/json_io.h"
#include "toa_imu_localization/sim/synthetic.h"

using namespace til;

namespace {
const char* kUsage = R"(Usage: scripts/bench_scaling [--duration S] [--bounded] [--window S] [--bs-file FILE] [--num-bs K]
                            [--range-sigma S] [--seed N] [--out FILE.json]

Runs the factor-graph estimator through the input path (pipeline::InputSequencer) on a synthetic flight of S seconds
(default 3600: 36,000 nodes at 10 Hz), generated sample by sample as it is consumed (synthetic::FlightStream), with
Gaussian 5 Hz ranges (default sigma 0.18 m; the first K base stations of --bs-file, default all of
config/base_stations.yaml), initialised from the flight's first pose. Prints the median / p95 / max per-update time
over the first and the last 10 % of the updates, the worst update of the whole flight and its number (a cost that
grows with the flight shows there first), the ratio last / first of the medians, the peak resident memory
(getrusage ru_maxrss) and the resident memory when the first tenth ended, and the ATE of the smoothed and the online
estimates against the flight's exact trajectory.
  --bounded    the bounded mode: a smoother window of --window seconds (default 5, the ROS nodes'), no history
               (keep_history false: each node's last estimate is scored as it leaves the window, then dropped);
               without it the full smoother, every node kept and refined at the end
  --out FILE   the figures as JSON (keys duration_s, num_nodes, bounded, window_s, first_median_ms,
               last_median_ms, median_ratio, first_max_ms, last_max_ms, max_ms, max_update, peak_rss_mb,
               rss_first_tenth_mb, ate_smoothed_m, ate_online_m, wall_s)
)";

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}
double pct(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, size_t(q * v.size()))];
}
double rssNowMb() {
  std::ifstream f("/proc/self/statm");
  long pages = 0, resident = 0;
  f >> pages >> resident;
  return double(resident) * double(sysconf(_SC_PAGESIZE)) / (1024.0 * 1024.0);
}

struct Args {
  double duration = 3600, sigma = 0.18, window = pipeline::kBoundedWindowS;
  bool bounded = false;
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
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string f = argv[i];
      auto val = [&]() -> std::string {
        if (i + 1 >= argc) usageError(f + " needs a value");
        return argv[++i];
      };
      if (f == "-h" || f == "--help") {
        std::cout << kUsage;
        std::exit(0);
      } else if (f == "--duration") a.duration = pipeline::numberArg(f, val());
      else if (f == "--bounded") a.bounded = true;
      else if (f == "--window") a.window = pipeline::numberArg(f, val());
      else if (f == "--num-bs") a.num_bs = int(pipeline::integerArg(f, val(), 0, 1000));
      else if (f == "--bs-file") a.bs_file = val();
      else if (f == "--range-sigma") a.sigma = pipeline::numberArg(f, val());
      else if (f == "--seed") a.seed = (unsigned long long)pipeline::integerArg(f, val(), 0, LONG_MAX);
      else if (f == "--out") a.out = val();
      else usageError("unknown option '" + f + "' (see --help)");
    }
  } catch (const std::invalid_argument& e) {
    usageError(e.what());
  }
  if (!(a.duration >= 20) || a.num_bs < 0 || !(a.sigma > 0) || !(a.window > 0))
    usageError("need --duration >= 20, --num-bs >= 0, --range-sigma > 0, --window > 0");
  return a;
}

// Per-update times of the first and the last tenth of an expected number of updates, and the worst of all, in
// constant memory.
struct Tenths {
  explicit Tenths(size_t expected) : tenth(std::max<size_t>(1, expected / 10)) {}
  void add(double ms) {
    if (first.size() < tenth) first.push_back(ms);
    last.push_back(ms);
    if (last.size() > tenth) last.pop_front();
    if (ms > max_ms) {
      max_ms = ms;
      max_update = count;
    }
    ++count;
  }
  size_t tenth;
  size_t count = 0, max_update = 0;
  double max_ms = 0.0;
  std::vector<double> first;
  std::deque<double> last;
};

// Squared position errors against the exact flight, summed as the nodes are scored.
struct AteSum {
  double sum = 0.0;
  size_t n = 0;
  void add(const synthetic::FlightTrajectory& traj, double start_s, const NavState& s) {
    sum += (s.pose.p_body_in_world - traj.evaluate(s.t_s - start_s).p_world).squaredNorm();
    ++n;
  }
  double rmse() const { return n ? std::sqrt(sum / double(n)) : std::nan(""); }
};

}  // namespace

int main(int argc, char** argv) {
  const Args a = parse(argc, argv);
  const auto t_wall = std::chrono::steady_clock::now();
  pipeline::OfflineOptions opt;
  try {
    opt.stations = loadStations(a.bs_file, a.num_bs);
  } catch (const std::exception& e) {
    usageError(e.what());
  }
  std::map<std::string, std::string> settings;
  if (a.bounded) settings = {{"smoother_window_s", std::to_string(a.window)}, {"keep_history", "false"}};
  synthetic::FlightOptions fo;
  fo.duration_s = a.duration;
  fo.seed = a.seed;
  synthetic::FlightStream flight(fo);
  const synthetic::FlightTrajectory& traj = flight.trajectory();
  const double start_s = flight.startS();
  const std::vector<BaseStation> bss = positionsOf(opt.stations);

  AteSum ate_smoothed, ate_online;
  Tenths times(size_t(a.duration * opt.estimator.node_rate_hz));
  double rss_first_tenth = 0.0;
  pipeline::SequencerEvents ev;
  ev.update = [&](const StreamUpdate& u, const Epoch&) {
    times.add(u.time_ms);
    ate_online.add(traj, start_s, u.state);
    if (times.first.size() == times.tenth && rss_first_tenth == 0.0) rss_first_tenth = rssNowMb();
  };
  const auto make = [&]() -> std::shared_ptr<StreamEstimator> {
    std::shared_ptr<StreamEstimator> e = pipeline::makeStreamEstimator("graph", opt, settings);
    static_cast<pipeline::GraphStreamEstimator&>(*e).estimator().onMarginalized(
        [&](const NavState& s) { ate_smoothed.add(traj, start_s, s); });
    return e;
  };
  pipeline::InputSequencer seq(pipeline::sequencerParamsFor(opt), make, ev);

  // The flight as a bag would play it: ground truth for the initialisation (its first second), each 5 Hz range
  // epoch (the ranges of each station from its own seeded stream, as gaussianRangeSource), then the IMU sample.
  std::vector<std::mt19937_64> rng;
  for (const auto& bs : bss) rng.emplace_back(a.seed * 1000003ULL + std::uint64_t(bs.id));
  std::normal_distribution<double> N01(0.0, 1.0);
  const size_t per_epoch = size_t(std::llround(fo.rate_hz / 5.0));
  synthetic::FlightSample fs;
  for (size_t k = 0; flight.next(&fs); ++k) {
    const double t = fs.imu.t_s;
    if (t - start_s <= 1.0) {
      StampedPose p;
      p.t_s = t;
      p.p_body_in_world = fs.truth.p_world;
      p.q_world_body = Quat(fs.truth.R_world_body).normalized();
      seq.addGroundTruth(p);
    }
    if (k % per_epoch == 0) {
      std::vector<RangeMeasurement> rs;
      for (size_t j = 0; j < bss.size(); ++j) {
        RangeMeasurement r;
        r.t_s = t;
        r.bs_id = bss[j].id;
        r.true_range_m = (fs.truth.p_world - bss[j].p_in_world).norm();
        r.range_m = r.true_range_m + a.sigma * N01(rng[j]);
        r.sigma_m = a.sigma;
        rs.push_back(r);
      }
      seq.addRanges(t, rs);
    }
    seq.addImu(fs.imu);
  }
  seq.finish();
  if (seq.failed() || seq.errors() > 0) {
    std::fprintf(stderr, "bench_scaling: the estimator failed: %s\n", seq.lastError().c_str());
    return 1;
  }
  // What is still in the estimator: the window (bounded) or every node, refined (full).
  for (const auto& s : seq.trajectory()) ate_smoothed.add(traj, start_s, s);
  const size_t nodes = seq.estimator().diagnostics().at("nodes");
  const auto parts =
      static_cast<const pipeline::GraphStreamEstimator&>(seq.estimator().active()).estimator().smoother().memoryBytes();
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  const double peak_mb = ru.ru_maxrss / 1024.0;
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_wall).count();
  const std::vector<double> first = times.first, last(times.last.begin(), times.last.end());
  if (first.empty() || last.empty()) {
    std::fprintf(stderr, "bench_scaling: no update\n");
    return 1;
  }
  const double ratio = median(last) / median(first);
  std::printf("bench_scaling: synthetic flight %.0f s, %zu nodes, %zu BSs, sigma %.2f m, %s\n", a.duration, nodes,
              bss.size(), a.sigma,
              a.bounded ? ("bounded mode, window " + std::to_string(a.window) + " s, no history").c_str()
                        : "full smoother");
  std::printf("first 10%% of updates: median %.3f ms, p95 %.3f ms, max %.3f ms\n", median(first), pct(first, 0.95),
              pct(first, 1.0));
  std::printf("last  10%% of updates: median %.3f ms, p95 %.3f ms, max %.3f ms\n", median(last), pct(last, 0.95),
              pct(last, 1.0));
  std::printf("worst update of all: %.3f ms (update %zu of %zu)\n", times.max_ms, times.max_update, times.count);
  std::printf("median ratio last/first: %.3f (target <= 1.5)\n", ratio);
  std::printf("resident memory: peak %.1f MB (getrusage), %.1f MB when the first tenth ended\n", peak_mb,
              rss_first_tenth);
  std::printf("the smoother's own data at the end (approximate, without allocator overhead):");
  for (const auto& kv : parts) std::printf(" %s %.1f MB", kv.first.c_str(), kv.second / 1048576.0);
  std::printf("\n");
  std::printf("ATE smoothed %.4f m (%zu nodes), online %.4f m; %.1f s wall\n", ate_smoothed.rmse(), ate_smoothed.n,
              ate_online.rmse(), wall_s);
  if (!a.out.empty()) {
    try {
      writeJsonFile(a.out, Json{{"duration_s", a.duration},
                                {"num_nodes", nodes},
                                {"bounded", a.bounded},
                                {"window_s", a.bounded ? Json(a.window) : Json()},
                                {"first_median_ms", median(first)},
                                {"last_median_ms", median(last)},
                                {"median_ratio", jsonNumber(ratio)},
                                {"first_max_ms", pct(first, 1.0)},
                                {"last_max_ms", pct(last, 1.0)},
                                {"max_ms", times.max_ms},
                                {"max_update", times.max_update},
                                {"peak_rss_mb", peak_mb},
                                {"rss_first_tenth_mb", rss_first_tenth},
                                {"ate_smoothed_m", jsonNumber(ate_smoothed.rmse())},
                                {"ate_online_m", jsonNumber(ate_online.rmse())},
                                {"wall_s", wall_s}});
    } catch (const std::exception& ex) {
      std::cerr << "bench_scaling: " << ex.what() << "\n";
      return 1;
    }
  }
  return 0;
}
