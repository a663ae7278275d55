#include "toa_imu_localization/eval/run_report.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>

#include "toa_imu_localization/eval/report.h"
#include "toa_imu_localization/eval/statistics.h"
#include "toa_imu_localization/io/dataset_io.h"

namespace til {
namespace pipeline {

namespace {

using eval::associateOrNone;
using eval::positionErrorsOrNan;

// The evaluation record of one trajectory (eval::evaluationRecord, docs/evaluation.md); null without a pair.
Json evaluation(const Trajectory& est, const Trajectory& gt, bool has_orientation, const eval::AssociationOptions& ao) {
  if (associateOrNone(est, gt, ao).empty()) return nullptr;
  eval::EvaluationOptions eo;
  eo.association = ao;
  return eval::evaluationRecord(eval::evaluateTrajectory(est, gt, eo), has_orientation);
}

// eval::timingStats of a per-update sample; zeros without samples (the files have always held 0 there).
eval::TimingStats statsOf(const std::vector<double>& v) {
  if (!v.empty()) return eval::timingStats(v);
  eval::TimingStats t;
  t.sum_s = t.mean_ms = t.median_ms = t.p95_ms = t.max_ms = 0.0;
  return t;
}

// Mean, median (with_median) and maximum of a per-update sample.
Json statsJson(const std::vector<double>& v, bool with_median) {
  const eval::TimingStats t = statsOf(v);
  Json j{{"mean", jsonNumber(t.mean_ms)}};
  if (with_median) j["median"] = jsonNumber(t.median_ms);
  j["max"] = jsonNumber(t.max_ms);
  return j;
}

void writeIntegrityCsv(const std::string& path, const std::vector<IntegrityRow>& rows) {
  std::ofstream f(path);
  if (!f) throw DatasetError("cannot write " + path);
  f << "t_s,state,statistic\n";
  f << std::setprecision(10);
  for (const auto& r : rows) f << r.t_s << "," << toString(r.state) << "," << r.statistic << "\n";
  if (!f) throw DatasetError("write failed: " + path);
}

}  // namespace

RunSummary summarize(const RunRecord& rec, const eval::AssociationOptions& ao) {
  RunSummary s;
  const auto es = associateOrNone(rec.smoothed, rec.groundtruth, ao), eo = associateOrNone(rec.online, rec.groundtruth, ao);
  s.has_ate = !es.empty() && !eo.empty();
  if (s.has_ate) {
    const auto a = eval::positionErrors(es), b = eval::positionErrors(eo);
    s.ate_smoothed_m = a.ate_rmse_m, s.rmse_xyz_smoothed_m = a.rmse_xyz_m, s.pairs_smoothed = a.count;
    s.ate_online_m = b.ate_rmse_m, s.rmse_xyz_online_m = b.rmse_xyz_m, s.pairs_online = b.count;
  }
  const auto od = associateOrNone(rec.odometry, rec.groundtruth, ao);
  s.has_ate_odometry = !od.empty();
  if (s.has_ate_odometry) s.ate_odometry_m = eval::positionErrors(od).ate_rmse_m;
  const eval::TimingStats t = statsOf(rec.update_ms);
  s.timing_mean_ms = t.mean_ms;
  s.timing_median_ms = t.median_ms;
  s.timing_p95_ms = t.p95_ms;
  s.timing_max_ms = t.max_ms;
  s.timing_total_s = t.sum_s;
  return s;
}

Json integrityJson(const RunRecord& rec, const eval::AssociationOptions& ao) {
  if (rec.integrity.empty()) return nullptr;
  const double t_end = rec.online.empty() ? rec.integrity.back().t_s : rec.online.back().t_s;
  const IntegritySummary s = summarizeIntegrity(rec.integrity, t_end);
  Json j{{"time_s", s.time_s},
         {"alarms", s.alarms},
         {"final_state", s.final_state},
         {"ever_ok", s.ever_ok},
         {"reinitialisations", rec.reinitialisations},
         {"suspect_stations", rec.suspect_stations},
         {"excluded_stations", rec.excluded_stations}};
  // A searched heading that the data did not decide (heading_search.h): null without a search.
  const auto hd = rec.diagnostics.find("heading_determined");
  j["heading_determined"] = hd == rec.diagnostics.end() ? Json(nullptr) : Json(hd->second > 0.5);
  j["ok_fraction_airborne"] = nullptr;
  j["errors_over_1m"] = nullptr;
  j["unflagged_errors_over_1m"] = nullptr;
  const Trajectory& gt = rec.groundtruth;
  if (gt.size() < 2) return j;
  // The part of the ground truth the run covered (a --duration run ends before the flight does).
  const double a = gt.front().t_s, b = std::min(gt.back().t_s, t_end);
  double ok = 0.0;
  for (size_t i = 0; i < rec.integrity.size(); ++i) {
    const double t0 = std::max(a, rec.integrity[i].t_s);
    const double t1 = std::min(b, i + 1 < rec.integrity.size() ? rec.integrity[i + 1].t_s : t_end);
    if (t1 > t0 && rec.integrity[i].state == IntegrityState::kOk) ok += t1 - t0;
  }
  j["ok_fraction_airborne"] = jsonNumber(b > a ? ok / (b - a) : NAN);
  size_t unflagged = 0, over = 0;
  for (const auto& pp : associateOrNone(rec.online, gt, ao)) {
    if ((pp.est.p_body_in_world - pp.gt.p_body_in_world).norm() <= 1.0) continue;
    ++over;
    bool flagged = false;
    for (const auto& row : rec.integrity)
      if (row.t_s >= pp.t_s - 2.0 && row.t_s <= pp.t_s && row.state != IntegrityState::kOk) flagged = true;
    unflagged += !flagged;
  }
  j["errors_over_1m"] = over;
  j["unflagged_errors_over_1m"] = unflagged;
  return j;
}

Json metricsJson(const RunRecord& rec, const ReportOptions& opt) {
  const Trajectory& gt = rec.groundtruth;
  const eval::AssociationOptions& ao = opt.association;
  const bool have_gt = !gt.empty();  // a flight without ground truth: no evaluation
  eval::PositionErrors es, eo;
  if (have_gt && !rec.smoothed.empty()) es = positionErrorsOrNan(rec.smoothed, gt, ao);
  if (have_gt && !rec.online.empty()) eo = positionErrorsOrNan(rec.online, gt, ao);
  const eval::TimingStats st = statsOf(rec.update_ms);
  // An estimator that produced nothing beyond the given initial state (e.g. multilateration with too few BSs)
  // has no ATE: null, not the zero error of the initial state.
  const bool no_estimate = rec.online.empty() || !have_gt;
  Json js;
  js["estimator"] = rec.estimator;
  js["num_nodes"] = rec.num_nodes;
  js["num_range_factors"] = rec.num_range_factors;
  js["ate_smoothed_m"] = jsonNumber(no_estimate ? NAN : es.ate_rmse_m);
  js["ate_online_m"] = jsonNumber(no_estimate ? NAN : eo.ate_rmse_m);
  js["ate_odometry_m"] = nullptr;
  if (have_gt && !rec.odometry.empty()) js["ate_odometry_m"] = jsonNumber(positionErrorsOrNan(rec.odometry, gt, ao).ate_rmse_m);
  js["rmse_xyz_smoothed_m"] = jsonVec3(es.rmse_xyz_m);
  js["rmse_xyz_online_m"] = jsonVec3(eo.rmse_xyz_m);
  js["max_error_smoothed_m"] = jsonNumber(es.max_m);
  js["timing_ms"] = {{"mean", jsonNumber(st.mean_ms)},
                     {"median", jsonNumber(st.median_ms)},
                     {"p95", jsonNumber(st.p95_ms)},
                     {"max", jsonNumber(st.max_ms)}};
  js["timing_total_s"] = jsonNumber(st.sum_s);
  // The stretch of flight the online estimates cover [s]: what a processing time compares with (real-time factor).
  js["online_duration_s"] = jsonNumber(rec.online.size() > 1 ? rec.online.back().t_s - rec.online.front().t_s : NAN);
  // The wall time of each whole step (the solver update plus what the estimator does around it, e.g. the other
  // heading hypotheses): what the online estimate waits for. Null where not measured (GTSAM's own timing).
  if (rec.step_ms.empty()) {
    js["step_timing_ms"] = nullptr;
  } else {
    const eval::TimingStats sp = statsOf(rec.step_ms);
    js["step_timing_ms"] = {{"mean", jsonNumber(sp.mean_ms)},
                            {"median", jsonNumber(sp.median_ms)},
                            {"p95", jsonNumber(sp.p95_ms)},
                            {"max", jsonNumber(sp.max_ms)},
                            {"total_s", jsonNumber(sp.sum_s)}};
  }
  js["reeliminated_groups"] = statsJson(rec.update_groups, true);
  js["relinearized_variables"] = statsJson(rec.update_relinearized, false);
  js["final_refinement"] = {{"iterations", rec.refine_iterations}, {"time_ms", jsonNumber(rec.refine_ms)}};
  js["updates_damped"] = rec.updates_damped;
  js["updates_failed"] = rec.updates_failed;
  js["rejected_inputs"] = Json::object();
  for (const auto& kv : rec.rejected) js["rejected_inputs"][kv.first] = kv.second;
  js["ranges_skipped_gt_gap"] = rec.epochs_skipped_gt_gap;  // TOA epochs without ranges (ground-truth gap)
  js["has_orientation"] = rec.has_orientation;
  js["evaluation"] = evaluation(no_estimate ? Trajectory{} : rec.smoothed, gt, rec.has_orientation, ao);
  js["evaluation_online"] = evaluation(have_gt ? rec.online : Trajectory{}, gt, rec.has_orientation, ao);
  js["integrity"] = integrityJson(rec, ao);
  js["diagnostics"] = Json::object();
  for (const auto& kv : rec.diagnostics) js["diagnostics"][kv.first] = jsonNumber(kv.second);
  js["cpu_s"] = jsonNumber(rec.cpu_s);
  js["max_rss_kb"] = rec.max_rss_kb;
  // The run's own counts (estimator failures; a ROS node's message counts and drops).
  if (!rec.extra.empty()) {
    js["run"] = Json::object();
    for (const auto& kv : rec.extra) js["run"][kv.first] = jsonNumber(kv.second);
  }
  js.update(opt.extra);
  return js;
}

RunSummary writeRunReport(const std::string& dir, const RunRecord& rec, const ReportOptions& opt) {
  std::filesystem::create_directories(dir);
  writeTum(dir + "/smoothed_tum.txt", rec.smoothed);
  writeTum(dir + "/online_tum.txt", rec.online);
  if (!rec.odometry.empty()) writeTum(dir + "/odometry_tum.txt", rec.odometry);
  if (opt.write_groundtruth && !rec.groundtruth.empty()) writeTum(dir + "/groundtruth_tum.txt", rec.groundtruth);
  if (!rec.integrity.empty()) writeIntegrityCsv(dir + "/integrity.csv", rec.integrity);
  writeJsonFile(dir + "/metrics.json", metricsJson(rec, opt));
  const RunSummary s = summarize(rec, opt.association);
  Json timing{{"per_update_ms", rec.update_ms},
              {"per_step_ms", rec.step_ms},
              {"mean_ms", jsonNumber(s.timing_mean_ms)},
              {"median_ms", jsonNumber(s.timing_median_ms)},
              {"p95_ms", jsonNumber(s.timing_p95_ms)},
              {"max_ms", jsonNumber(s.timing_max_ms)},
              {"total_s", jsonNumber(s.timing_total_s)}};
  // The graph's work per update, beside its time (where an update's time goes: docs/realtime.md).
  if (!rec.update_groups.empty() && rec.update_groups.size() == rec.update_ms.size())
    timing["per_update_groups"] = rec.update_groups;
  if (!rec.update_relinearized.empty() && rec.update_relinearized.size() == rec.update_ms.size())
    timing["per_update_relinearized"] = rec.update_relinearized;
  writeJsonFile(dir + "/timing.json", timing);
  return s;
}

Json latencyJson(const std::vector<double>& latency_ms) {
  if (latency_ms.empty()) return nullptr;
  std::vector<double> l = latency_ms;
  std::sort(l.begin(), l.end());
  return {{"p50", jsonNumber(eval::nearestRank(l, 0.50))},
          {"p99", jsonNumber(eval::nearestRank(l, 0.99))},
          {"max", jsonNumber(l.back())},
          {"count", l.size()}};
}

}  // namespace pipeline
}  // namespace til
