/// @file sweep_report.cpp
/// @brief results.json, results.csv, errors.csv and trajectories/ of a sweep.
#include "toa_imu_localization/experiment/sweep_report.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "toa_imu_localization/eval/paper_reference.h"

namespace til {
namespace pipeline {

namespace {

std::ofstream openOut(const std::string& path) {
  std::ofstream f(path, std::ios::trunc);
  if (!f) throw std::runtime_error("cannot write " + path);
  return f;
}

void checkWritten(std::ofstream& f, const std::string& path) {
  f.flush();
  if (!f) throw std::runtime_error("failed writing " + path);
}

// A CSV cell: 9 significant digits, empty for NaN.
std::string cell(double v) {
  if (!std::isfinite(v)) return "";
  char b[40];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}

Json timingJson(const eval::TimingStats& t) {
  return {{"updates", t.count},
          {"sum_s", jsonNumber(t.sum_s)},
          {"mean_ms", jsonNumber(t.mean_ms)},
          {"median_ms", jsonNumber(t.median_ms)},
          {"p95_ms", jsonNumber(t.p95_ms)},
          {"max_ms", jsonNumber(t.max_ms)}};
}

// The evaluation record (the one every tool writes) with the aligned ATE beside the unaligned one.
Json evaluationJson(const eval::EvaluationReport& r, double ate_aligned) {
  Json j = eval::evaluationRecord(r);
  j["ate_aligned_m"] = jsonNumber(ate_aligned);
  return j;
}

}  // namespace

Json sweepRecordJson(const SweepRun& r) {
  const SweepJob& j = r.job;
  Json o;
  o["scenario"] = j.scenario;
  o["scenario_label"] = eval::paper::scenarioLabel(j.scenario);
  o["mode"] = j.mode;
  o["num_bs"] = j.num_bs;
  o["seed"] = j.seed;
  o["ok"] = r.ok;
  if (!r.ok) {
    o["error"] = r.error;
    return o;
  }
  o["smoothed"] = evaluationJson(r.smoothed, r.ate_aligned_smoothed);
  o["online"] = evaluationJson(r.online, r.ate_aligned_online);
  eval::paper::TableIIIRow p;
  if (eval::paper::tableIII(j.scenario, j.num_bs, &p)) {
    o["paper"] = {{"ate_m", p.ate_m},
                  {"rmse_xyz_m", Json::array({p.ex_m, p.ey_m, p.ez_m})},
                  {"rpe_t_m", p.rpe_t_m},
                  {"rpe_r_deg", p.rpe_r_deg}};
    o["ratio_ate"] = jsonNumber(r.smoothed.position.ate_rmse_m / p.ate_m);
  } else {
    o["paper"] = nullptr;
    o["ratio_ate"] = nullptr;
  }
  const double target = eval::paper::targetAte(j.scenario, j.mode, j.num_bs);
  o["target_ate_m"] = jsonNumber(target);
  o["target_met"] = std::isfinite(target) ? Json(r.smoothed.position.ate_rmse_m <= target) : Json(nullptr);
  eval::paper::TableIIRow t2;
  const bool has2 = eval::paper::tableII(j.scenario, &t2);
  o["toa"] = Json::array();
  for (const auto& t : r.toa) {
    const bool paper_bs = has2 && t.bs_id >= 1 && t.bs_id <= 5;
    o["toa"].push_back({{"bs_id", t.bs_id},
                        {"count", t.count},
                        {"missed", t.missed},
                        {"mean_m", jsonNumber(t.mean)},
                        {"std_m", jsonNumber(t.std)},
                        {"max_abs_m", jsonNumber(t.max_abs)},
                        {"paper_mean_m", paper_bs ? jsonNumber(t2.mean_m[t.bs_id - 1]) : Json(nullptr)},
                        {"paper_std_m", paper_bs ? jsonNumber(t2.std_m[t.bs_id - 1]) : Json(nullptr)}});
  }
  o["timing"] = timingJson(r.timing);
  o["refine_ms"] = jsonNumber(r.refine_ms);
  o["wall_s"] = jsonNumber(r.wall_s);
  o["num_nodes"] = r.nodes;
  o["num_range_factors"] = r.range_factors;
  o["updates_damped"] = r.damped;
  o["updates_failed"] = r.failed;
  o["warnings"] = r.warnings;
  o["rejected"] = Json::object();
  for (const auto& kv : r.rejected) o["rejected"][kv.first] = kv.second;
  return o;
}

Json sweepResultsJson(const SweepDescription& d, const std::vector<SweepRun>& runs) {
  Json f;
  f["generated"] = d.generated;
  f["data"] = d.data;
  f["scenario_dir"] = d.options.scenario_dir;
  f["range_robust_kernel"] = d.options.robust_kernel;
  f["range_robust_threshold"] = jsonNumber(d.options.robust_threshold);
  f["estimator_settings"] = Json::object();
  for (const auto& kv : d.options.estimator_settings) f["estimator_settings"][kv.first] = kv.second;
  f["duration_s"] = jsonNumber(d.duration_s);
  f["quick"] = d.quick;
  f["seeds"] = d.seeds;
  f["first_seed"] = d.first_seed;
  f["threads"] = d.threads;
  f["radio_serialized"] = d.options.serialize_radio;
  f["num_runs"] = runs.size();
  f["sweep_wall_s"] = jsonNumber(d.sweep_wall_s);
  f["sweep_cpu_s"] = jsonNumber(d.sweep_cpu_s);
  f["loadavg_start"] = d.loadavg_start;
  f["loadavg_end"] = d.loadavg_end;
  const MachineInfo& m = d.machine;
  f["machine"] = {{"cpu", m.cpu},       {"logical_cpus", m.logical_cpus}, {"kernel", m.kernel},
                  {"os", m.os},         {"memory", m.memory},             {"compiler", m.compiler},
                  {"build", m.build}};
  f["evaluation"] = {{"association", "nearest"},
                     {"max_dt_s", 0.02},
                     {"aligned", false},
                     {"rpe_consecutive", "consecutive 10 Hz nodes"},
                     {"rpe_1s", "1 s apart"}};
  f["paper_timing"] = {{"sum_s", eval::paper::kTimingSum_s},
                       {"mean_ms", eval::paper::kTimingMean_ms},
                       {"median_ms", eval::paper::kTimingMedian_ms}};
  if (d.has_timing_run) {
    const SweepRun& t = d.timing_run;
    f["timing_run"] = {{"scenario", t.job.scenario},
                       {"mode", t.job.mode},
                       {"num_bs", t.job.num_bs},
                       {"seed", t.job.seed},
                       {"threads", 1},
                       {"timing", timingJson(t.timing)},
                       {"refine_ms", jsonNumber(t.refine_ms)},
                       {"ate_m", jsonNumber(t.smoothed.position.ate_rmse_m)}};
  }
  f["records"] = Json::array();
  for (const auto& r : runs) f["records"].push_back(sweepRecordJson(r));
  return f;
}

void writeSweepResults(const std::string& dir, const SweepDescription& d, const std::vector<SweepRun>& runs) {
  writeJsonFile(dir + "/results.json", sweepResultsJson(d, runs));
  // results.csv: one line per run.
  {
    const std::string path = dir + "/results.csv";
    std::ofstream f = openOut(path);
    f << "scenario,mode,num_bs,seed,ok,ate_m,ex_m,ey_m,ez_m,ate_aligned_m,median_m,max_m,rpe_t_m,rpe_r_deg,"
         "rpe1s_t_m,rpe1s_r_deg,rot_rmse_deg,rot_roll_pitch_deg,rot_yaw_deg,ate_online_m,ex_online_m,ey_online_m,"
         "ez_online_m,paper_ate_m,ratio_ate,target_ate_m,target_met,update_sum_s,update_mean_ms,update_median_ms,"
         "update_p95_ms,update_max_ms,updates_damped,updates_failed\n";
    for (const auto& r : runs) {
      const SweepJob& j = r.job;
      f << j.scenario << "," << j.mode << "," << j.num_bs << "," << j.seed << "," << (r.ok ? 1 : 0);
      if (!r.ok) {
        f << std::string(29, ',') << "\n";
        continue;
      }
      const auto& s = r.smoothed;
      const auto& o = r.online;
      eval::paper::TableIIIRow p{NAN, NAN, NAN, NAN, NAN, NAN};
      eval::paper::tableIII(j.scenario, j.num_bs, &p);
      const double target = eval::paper::targetAte(j.scenario, j.mode, j.num_bs);
      f << "," << cell(s.position.ate_rmse_m) << "," << cell(s.position.rmse_xyz_m.x()) << ","
        << cell(s.position.rmse_xyz_m.y()) << "," << cell(s.position.rmse_xyz_m.z()) << ","
        << cell(r.ate_aligned_smoothed) << "," << cell(s.position.median_m) << "," << cell(s.position.max_m) << ","
        << cell(s.rpe_consecutive.rmse_trans_m) << "," << cell(s.rpe_consecutive.rmse_rot_deg) << ","
        << cell(s.rpe_delta.rmse_trans_m) << "," << cell(s.rpe_delta.rmse_rot_deg) << ","
        << cell(s.rotation.rmse_deg) << "," << cell(s.rotation.rmse_roll_pitch_deg) << ","
        << cell(s.rotation.rmse_yaw_deg) << "," << cell(o.position.ate_rmse_m) << ","
        << cell(o.position.rmse_xyz_m.x()) << "," << cell(o.position.rmse_xyz_m.y()) << ","
        << cell(o.position.rmse_xyz_m.z()) << "," << cell(p.ate_m) << "," << cell(s.position.ate_rmse_m / p.ate_m)
        << "," << cell(target) << ","
        << (std::isfinite(target) ? (s.position.ate_rmse_m <= target ? "1" : "0") : "") << ","
        << cell(r.timing.sum_s) << "," << cell(r.timing.mean_ms) << "," << cell(r.timing.median_ms) << ","
        << cell(r.timing.p95_ms) << "," << cell(r.timing.max_ms) << "," << r.damped << "," << r.failed << "\n";
    }
    checkWritten(f, path);
  }
  // errors.csv: signed per-axis error of every smoothed node of every run (box plots, error over time).
  {
    const std::string path = dir + "/errors.csv";
    std::ofstream f = openOut(path);
    f << "scenario,mode,num_bs,seed,t_s,err_x_m,err_y_m,err_z_m,err_m\n";
    char b[160];
    for (const auto& r : runs) {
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
  std::error_code ec;
  std::filesystem::create_directories(dir + "/trajectories", ec);
  if (ec) throw std::runtime_error("cannot create " + dir + "/trajectories: " + ec.message());
  for (const auto& r : runs) {
    if (!r.ok || r.job.seed != d.first_seed) continue;
    const std::string path = dir + "/trajectories/" + r.job.scenario + "_" + r.job.mode + "_" +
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
}

}  // namespace pipeline
}  // namespace til
