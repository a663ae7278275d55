/// @file sweep.cpp
/// @brief The sweep's job grid, one run, and the worker pool.
#include "toa_imu_localization/experiment/sweep.h"

#include "toa_imu_localization/common/deployment.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>
#include <numeric>
#include <thread>

#include "toa_imu_localization/experiment/offline_run.h"

namespace til {
namespace pipeline {

namespace {
// Serialises range generation when SweepOptions::serialize_radio is set (FFTW's planner, see there).
std::mutex g_radio_mutex;
}  // namespace

std::string SweepJob::name() const {
  return scenario + "_" + mode + "_" + std::to_string(num_bs) + "bs_s" + std::to_string(seed);
}

std::vector<SweepJob> jobGrid(const std::vector<std::string>& scenarios, const std::vector<int>& bs_counts,
                              const std::vector<std::string>& modes, int first_seed, int seeds) {
  std::vector<SweepJob> jobs;
  for (const auto& s : scenarios)
    for (int k : bs_counts)
      for (const auto& m : modes)
        for (int i = 0; i < seeds; ++i) jobs.push_back({s, m, k, first_seed + i});
  return jobs;
}

SweepRun runSweepJob(const SweepJob& j, const Dataset& data, const SweepOptions& opt) {
  SweepRun rec;
  rec.job = j;
  const auto t_start = std::chrono::steady_clock::now();
  try {
    const auto base = toaRangeSource(opt.scenario_dir, j.scenario, j.mode, std::uint64_t(j.seed));
    const bool serialize = opt.serialize_radio;
    const RangeSource source = [&base, serialize](const Trajectory& gt, const std::vector<double>& epochs,
                                                  const std::vector<StationConfig>& bss) {
      if (!serialize) return base(gt, epochs, bss);
      std::lock_guard<std::mutex> lock(g_radio_mutex);
      return base(gt, epochs, bss);
    };
    OfflineOptions o;
    o.stations = loadStations(opt.bs_file, j.num_bs);
    o.duration_s = opt.duration_s;
    o.estimator.range_robust_kernel = opt.robust_kernel;
    o.estimator.range_gate_sigmas = opt.gate_sigmas;
    o.estimator.range_robust_threshold = opt.robust_threshold;
    const ParamTable settings = o.estimator.table();
    for (const auto& kv : opt.estimator_settings) settings.set(kv.first, kv.second);
    size_t warnings = 0;
    const auto res = runOffline(data, o, source, [&warnings](const std::string&) { ++warnings; });
    eval::EvaluationOptions eo;  // nearest ground-truth pose within 20 ms, unaligned: the paper's evaluation
    rec.smoothed = eval::evaluateTrajectory(res.smoothed, data.groundtruth, eo);
    rec.online = eval::evaluateTrajectory(res.online, data.groundtruth, eo);
    eval::EvaluationOptions ea = eo;
    ea.align = true;
    rec.ate_aligned_smoothed = eval::evaluateTrajectory(res.smoothed, data.groundtruth, ea).position.ate_rmse_m;
    rec.ate_aligned_online = eval::evaluateTrajectory(res.online, data.groundtruth, ea).position.ate_rmse_m;
    rec.toa = eval::toaStats(res.ranges, j.num_bs);
    rec.timing = eval::timingStats(res.update_ms);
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

std::vector<SweepRun> runSweep(const std::vector<SweepJob>& jobs, const Dataset& data, const SweepOptions& opt,
                               int threads, const std::function<void(size_t, const SweepRun&)>& progress) {
  std::vector<size_t> order(jobs.size());
  std::iota(order.begin(), order.end(), size_t(0));
  std::stable_sort(order.begin(), order.end(), [&](size_t x, size_t y) { return jobs[x].num_bs < jobs[y].num_bs; });
  std::vector<SweepRun> runs(jobs.size());
  std::atomic<size_t> next{0};
  std::mutex done_mutex;
  size_t done = 0;
  const auto worker = [&]() {
    for (;;) {
      const size_t n = next++;
      if (n >= jobs.size()) return;
      const size_t i = order[n];
      SweepRun r = runSweepJob(jobs[i], data, opt);
      std::lock_guard<std::mutex> lock(done_mutex);
      ++done;
      if (progress) progress(done, r);
      runs[i] = std::move(r);
    }
  };
  std::vector<std::thread> pool;
  const int n = std::max(1, std::min<int>(threads, int(jobs.size())));
  for (int t = 0; t < n; ++t) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
  return runs;
}

}  // namespace pipeline
}  // namespace til
