/// @file report.cpp
/// @brief evaluateTrajectory() and its JSON output.
#include "toa_imu_localization/eval/report.h"

#include <cmath>
#include <cstdio>
#include <fstream>

#include "toa_imu_localization/io/dataset_io.h"

namespace til {
namespace eval {

namespace {

Json rpeRecord(const RelativeErrors& e, bool has_orientation) {
  Json j;
  j["trans_m"] = jsonNumber(e.rmse_trans_m);
  j["rot_deg"] = has_orientation ? jsonNumber(e.rmse_rot_deg) : Json(nullptr);
  j["count"] = e.count;
  return j;
}

std::string deltaName(double s) {
  char buf[40];
  std::snprintf(buf, sizeof(buf), "rpe_%gs", s);
  return buf;
}

}  // namespace

EvaluationReport evaluateTrajectory(const Trajectory& est, const Trajectory& gt, const EvaluationOptions& opt) {
  EvaluationReport r;
  r.options = opt;
  std::vector<PosePair> pairs = associate(est, gt, opt.association);
  if (opt.align) {
    r.alignment = umeyamaAlignment(pairs);
    pairs = applyTransform(pairs, r.alignment);
  }
  r.count = pairs.size();
  r.est_poses = est.size();
  r.unmatched = est.size() - pairs.size();
  r.position = positionErrors(pairs);
  r.rotation = rotationErrors(pairs);
  r.rpe_consecutive = relativeErrorsByCount(pairs, 1);
  r.rpe_delta = relativeErrorsByTime(pairs, opt.rpe_delta_s);
  return r;
}

Json evaluationRecord(const EvaluationReport& r, bool has_orientation) {
  const PositionErrors& p = r.position;
  const auto rot = [has_orientation](double v) { return has_orientation ? jsonNumber(v) : Json(nullptr); };
  Json j;
  j["ate_m"] = jsonNumber(p.ate_rmse_m);
  j["rmse_xyz_m"] = Json::array({jsonNumber(p.rmse_xyz_m.x()), jsonNumber(p.rmse_xyz_m.y()), jsonNumber(p.rmse_xyz_m.z())});
  j["mean_m"] = jsonNumber(p.mean_m);
  j["median_m"] = jsonNumber(p.median_m);
  j["max_m"] = jsonNumber(p.max_m);
  const auto cdf = [](const PositionErrors::CdfPoints& c) {
    return Json{{"p50", jsonNumber(c.p50)}, {"p80", jsonNumber(c.p80)}, {"p90", jsonNumber(c.p90)}};
  };
  j["horizontal_error_m"] = cdf(p.horizontal_m);
  j["vertical_error_m"] = cdf(p.vertical_m);
  j["rot_rmse_deg"] = rot(r.rotation.rmse_deg);
  j["rot_rmse_roll_pitch_deg"] = rot(r.rotation.rmse_roll_pitch_deg);
  j["rot_rmse_yaw_deg"] = rot(r.rotation.rmse_yaw_deg);
  j["rot_max_deg"] = rot(r.rotation.max_deg);
  j["rpe_consecutive"] = rpeRecord(r.rpe_consecutive, has_orientation);
  j[deltaName(r.options.rpe_delta_s)] = rpeRecord(r.rpe_delta, has_orientation);
  j["count"] = r.count;
  j["est_poses"] = r.est_poses;
  j["unmatched"] = r.unmatched;
  j["aligned"] = r.options.align;
  j["association"] = r.options.association.method == Association::kNearest ? "nearest" : "interpolate";
  j["max_dt_s"] = jsonNumber(r.options.association.max_dt_s);
  return j;
}

void writeErrorCsv(const std::string& path, const Trajectory& est, const Trajectory& gt, const EvaluationOptions& opt,
                   const EvaluationReport& r) {
  std::vector<PosePair> pairs = associate(est, gt, opt.association);
  if (opt.align) pairs = applyTransform(pairs, r.alignment);
  std::ofstream csv(path, std::ios::trunc);
  csv << "t_s,err_x_m,err_y_m,err_z_m,err_m,rot_err_deg\n";
  char line[256];
  for (const auto& p : pairs) {
    const Vec3 e = p.est.p_body_in_world - p.gt.p_body_in_world;
    const double rot = p.gt.q_world_body.angularDistance(p.est.q_world_body) * 180.0 / M_PI;
    std::snprintf(line, sizeof line, "%.9f,%.9g,%.9g,%.9g,%.9g,%.9g\n", p.t_s, e.x(), e.y(), e.z(), e.norm(), rot);
    csv << line;
  }
  csv.flush();
  if (!csv) throw DatasetError("cannot write the CSV file " + path);
}

std::string toJson(const EvaluationReport& r) { return jsonText(evaluationRecord(r)); }

}  // namespace eval
}  // namespace til
