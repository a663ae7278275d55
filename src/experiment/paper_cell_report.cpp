/// @file paper_cell_report.cpp
/// @brief A paper cell's files: its records (results.json's), errors.csv and trajectories/.
#include "toa_imu_localization/experiment/paper_cell.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "toa_imu_localization/common/machine_info.h"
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

Json paperRunJson(const PaperRun& r) {
  const PaperRun& j = r;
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

void writePaperCell(const std::string& dir, const std::vector<PaperRun>& runs, double duration_s) {
  {
    Json f;
    f["duration_s"] = jsonNumber(duration_s);
    const MachineInfo m = machineInfo();
    f["machine"] = {{"cpu", m.cpu},       {"logical_cpus", m.logical_cpus}, {"kernel", m.kernel},
                    {"os", m.os},         {"memory", m.memory},             {"compiler", m.compiler},
                    {"build", m.build}};
    f["paper_timing"] = {{"sum_s", eval::paper::kTimingSum_s},
                         {"mean_ms", eval::paper::kTimingMean_ms},
                         {"median_ms", eval::paper::kTimingMedian_ms}};
    f["records"] = Json::array();
    for (const auto& r : runs) f["records"].push_back(paperRunJson(r));
    writeJsonFile(dir + "/records.json", f);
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
        std::snprintf(b, sizeof b, ",%d,%d,%.2f,%.5f,%.5f,%.5f,%.5f\n", r.num_bs, r.seed, p.t_s - t0, e.x(),
                      e.y(), e.z(), e.norm());
        f << r.scenario << "," << r.mode << b;
      }
    }
    checkWritten(f, path);
  }
  // trajectories/: estimate and associated ground truth (position, attitude wxyz) of every run.
  std::error_code ec;
  std::filesystem::create_directories(dir + "/trajectories", ec);
  if (ec) throw std::runtime_error("cannot create " + dir + "/trajectories: " + ec.message());
  for (const auto& r : runs) {
    if (!r.ok) continue;
    const std::string path = dir + "/trajectories/" + r.scenario + "_" + r.mode + "_" +
                             std::to_string(r.num_bs) + "bs.csv";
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
