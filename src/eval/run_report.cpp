#include "toa_imu_localization/eval/run_report.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "toa_imu_localization/io/dataset_io.h"
#include "toa_imu_localization/io/json_io.h"
#include "toa_imu_localization/eval/metrics.h"
#include "toa_imu_localization/eval/report.h"
#include "toa_imu_localization/eval/statistics.h"

namespace til {
namespace pipeline {

namespace {
bool ate(const Trajectory& est, const Trajectory& gt, double* ate_m, Vec3* xyz, size_t* n) {
  if (est.empty() || gt.empty()) return false;
  try {
    const auto pairs = eval::associate(est, gt);
    const auto e = eval::positionErrors(pairs);
    *ate_m = e.ate_rmse_m;
    *xyz = e.rmse_xyz_m;
    *n = e.count;
    return true;
  } catch (const std::exception&) {
    return false;
  }
}
// The evaluation record of est against gt (the same one offline_run and evaluate write); null without ground truth
// or without a single associated pair.
Json evaluation(const Trajectory& est, const Trajectory& gt) {
  if (est.empty() || gt.empty()) return nullptr;
  try {
    return eval::evaluationRecord(eval::evaluateTrajectory(est, gt));
  } catch (const std::exception&) {
    return nullptr;
  }
}
}  // namespace

RunSummary summarize(const RunRecord& rec) {
  RunSummary s;
  s.has_ate = ate(rec.smoothed, rec.groundtruth, &s.ate_smoothed_m, &s.rmse_xyz_smoothed_m, &s.pairs_smoothed) &&
              ate(rec.online, rec.groundtruth, &s.ate_online_m, &s.rmse_xyz_online_m, &s.pairs_online);
  Vec3 xyz;
  size_t n = 0;
  s.has_ate_odometry = ate(rec.odometry, rec.groundtruth, &s.ate_odometry_m, &xyz, &n);
  if (!rec.update_ms.empty()) {  // without updates the fields stay 0
    const eval::TimingStats t = eval::timingStats(rec.update_ms);
    s.timing_mean_ms = t.mean_ms;
    s.timing_median_ms = t.median_ms;
    s.timing_p95_ms = t.p95_ms;
    s.timing_max_ms = t.max_ms;
  }
  return s;
}

RunSummary writeRunReport(const std::string& dir, const RunRecord& rec) {
  std::filesystem::create_directories(dir);
  writeTum(dir + "/smoothed_tum.txt", rec.smoothed);
  writeTum(dir + "/online_tum.txt", rec.online);
  if (!rec.odometry.empty()) writeTum(dir + "/odometry_tum.txt", rec.odometry);
  if (!rec.groundtruth.empty()) writeTum(dir + "/groundtruth_tum.txt", rec.groundtruth);
  const RunSummary s = summarize(rec);
  writeJsonFile(dir + "/timing.json", Json{{"per_update_ms", rec.update_ms}});
  Json js;
  if (s.has_ate) {
    js["ate_smoothed_m"] = jsonNumber(s.ate_smoothed_m);
    js["ate_online_m"] = jsonNumber(s.ate_online_m);
    js["rmse_xyz_smoothed_m"] = jsonVec3(s.rmse_xyz_smoothed_m);
    js["rmse_xyz_online_m"] = jsonVec3(s.rmse_xyz_online_m);
  }
  js["ate_odometry_m"] = s.has_ate_odometry ? jsonNumber(s.ate_odometry_m) : Json(nullptr);
  js["odometry_latency_ms"] = nullptr;
  if (!rec.odometry_latency_ms.empty()) {
    std::vector<double> l = rec.odometry_latency_ms;
    std::sort(l.begin(), l.end());
    // Nearest-rank percentiles.
    js["odometry_latency_ms"] = {{"p50", jsonNumber(eval::nearestRank(l, 0.50))},
                                 {"p99", jsonNumber(eval::nearestRank(l, 0.99))},
                                 {"max", jsonNumber(l.back())},
                                 {"count", l.size()}};
  }
  js["num_nodes"] = rec.smoothed.size();
  js["timing_ms"] = {{"mean", jsonNumber(s.timing_mean_ms)},
                     {"median", jsonNumber(s.timing_median_ms)},
                     {"p95", jsonNumber(s.timing_p95_ms)},
                     {"max", jsonNumber(s.timing_max_ms)}};
  js["rejected_inputs"] = Json::object();
  for (const auto& kv : rec.rejected) js["rejected_inputs"][kv.first] = kv.second;
  js["run"] = Json::object();
  for (const auto& kv : rec.extra) js["run"][kv.first] = jsonNumber(kv.second);
  js["evaluation"] = evaluation(rec.smoothed, rec.groundtruth);
  js["evaluation_online"] = evaluation(rec.online, rec.groundtruth);
  writeJsonFile(dir + "/metrics.json", js);
  return s;
}

}  // namespace pipeline
}  // namespace til
