/// @file paper_cell.cpp
/// @brief One cell of the paper's evaluation: the ranges generated once, one run per BS count.
#include "toa_imu_localization/experiment/paper_cell.h"

#include <algorithm>
#include <chrono>
#include <memory>
#include <optional>
#include <stdexcept>

#include "toa_imu_localization/common/deployment.h"
#include "toa_imu_localization/experiment/offline_run.h"
#include "toa_imu_localization/experiment/offline_tool.h"

namespace til {
namespace pipeline {

namespace {

// The cell's range source: the radio layer run once, for every station of the largest BS count, on the first call;
// each call returns the ranges of the stations it is given. The flight (ground truth, epochs) is the same for every
// run of the cell (one dataset, one duration); a call with another flight is a programming error.
class SharedRanges {
 public:
  SharedRanges(RangeSource base, std::vector<StationConfig> all) : base_(std::move(base)), all_(std::move(all)) {}

  std::vector<RangeMeasurement> operator()(const Trajectory& gt, const std::vector<double>& epochs,
                                           const std::vector<StationConfig>& stations) {
    if (!ranges_) {
      ranges_ = base_(gt, epochs, all_);
      epochs_ = epochs;
    } else if (epochs != epochs_) {
      throw std::logic_error("paper cell: runs of one cell asked for ranges of different flights");
    }
    std::vector<RangeMeasurement> out;
    out.reserve(ranges_->size());
    for (const auto& r : *ranges_)
      for (const auto& s : stations)
        if (s.bs.id == r.bs_id) {
          out.push_back(r);
          break;
        }
    return out;
  }

 private:
  RangeSource base_;
  std::vector<StationConfig> all_;
  std::optional<std::vector<RangeMeasurement>> ranges_;
  std::vector<double> epochs_;
};

PaperRun runOne(const PaperCell& c, int num_bs, const Dataset& data, const PaperCellOptions& opt,
                const RangeSource& source) {
  PaperRun rec;
  rec.scenario = c.scenario;
  rec.mode = c.mode;
  rec.num_bs = num_bs;
  rec.seed = c.seed;
  const auto t_start = std::chrono::steady_clock::now();
  try {
    OfflineOptions o;
    o.stations = loadStations(opt.bs_file, num_bs);
    o.duration_s = opt.duration_s;
    o.estimator.range_robust_kernel = opt.robust_kernel;
    o.estimator.range_gate_sigmas = opt.gate_sigmas;
    o.estimator.range_robust_threshold = opt.robust_threshold;
    const ParamTable settings = o.estimator.table();
    for (const auto& kv : opt.estimator_settings) settings.set(kv.first, kv.second);
    size_t warnings = 0;
    const auto res = runOffline(data, o, source, [&warnings](const std::string&) { ++warnings; });
    // A cell whose estimator failed (even once, restarted) is no result of the paper's experiment.
    if (res.errors > 0) throw std::runtime_error("the estimator failed: " + res.last_error);
    eval::EvaluationOptions eo;  // nearest ground-truth pose within 20 ms, unaligned: the paper's evaluation
    // Nor is one offline_run would refuse (noResultReason): lost at the end, never trusted, diverged.
    const std::string why = noResultReason(graphRecord(res), data.groundtruth, eo.association);
    if (!why.empty()) throw std::runtime_error(why);
    rec.smoothed = eval::evaluateTrajectory(res.smoothed, data.groundtruth, eo);
    rec.online = eval::evaluateTrajectory(res.online, data.groundtruth, eo);
    eval::EvaluationOptions ea = eo;
    ea.align = true;
    rec.ate_aligned_smoothed = eval::evaluateTrajectory(res.smoothed, data.groundtruth, ea).position.ate_rmse_m;
    rec.ate_aligned_online = eval::evaluateTrajectory(res.online, data.groundtruth, ea).position.ate_rmse_m;
    rec.toa = eval::toaStats(res.ranges, num_bs);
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

}  // namespace

std::vector<PaperRun> runPaperCell(const PaperCell& c, const Dataset& data, const PaperCellOptions& opt) {
  if (c.bs_counts.empty()) throw std::invalid_argument("paper cell: no BS count");
  const int max_bs = *std::max_element(c.bs_counts.begin(), c.bs_counts.end());
  auto shared = std::make_shared<SharedRanges>(toaRangeSource(opt.scenario_dir, c.scenario, c.mode,
                                                              std::uint64_t(c.seed)),
                                               loadStations(opt.bs_file, max_bs));
  const RangeSource source = [shared](const Trajectory& gt, const std::vector<double>& epochs,
                                      const std::vector<StationConfig>& bss) { return (*shared)(gt, epochs, bss); };
  std::vector<PaperRun> runs;
  for (int k : c.bs_counts) runs.push_back(runOne(c, k, data, opt, source));
  return runs;
}

}  // namespace pipeline
}  // namespace til
