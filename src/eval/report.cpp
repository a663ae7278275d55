/// @file report.cpp
/// @brief evaluateTrajectory() and its JSON output.
#include "toa_imu_localization/eval/report.h"

#include <cmath>
#include <cstdio>
#include <sstream>

namespace til {
namespace eval {

namespace {

std::string num(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

std::string rpeJson(const RelativeErrors& e) {
  return "{\"trans_m\": " + num(e.rmse_trans_m) + ", \"rot_deg\": " + num(e.rmse_rot_deg) +
         ", \"count\": " + std::to_string(e.count) + "}";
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

std::string toJson(const EvaluationReport& r) {
  std::ostringstream o;
  const PositionErrors& p = r.position;
  o << "{\n"
    << "  \"ate_m\": " << num(p.ate_rmse_m) << ",\n"
    << "  \"rmse_xyz_m\": [" << num(p.rmse_xyz_m.x()) << ", " << num(p.rmse_xyz_m.y()) << ", "
    << num(p.rmse_xyz_m.z()) << "],\n"
    << "  \"mean_m\": " << num(p.mean_m) << ",\n"
    << "  \"median_m\": " << num(p.median_m) << ",\n"
    << "  \"max_m\": " << num(p.max_m) << ",\n"
    << "  \"rot_rmse_deg\": " << num(r.rotation.rmse_deg) << ",\n"
    << "  \"rot_rmse_roll_pitch_deg\": " << num(r.rotation.rmse_roll_pitch_deg) << ",\n"
    << "  \"rot_rmse_yaw_deg\": " << num(r.rotation.rmse_yaw_deg) << ",\n"
    << "  \"rot_max_deg\": " << num(r.rotation.max_deg) << ",\n"
    << "  \"rpe_consecutive\": " << rpeJson(r.rpe_consecutive) << ",\n"
    << "  \"" << deltaName(r.options.rpe_delta_s) << "\": " << rpeJson(r.rpe_delta) << ",\n"
    << "  \"count\": " << r.count << ",\n"
    << "  \"est_poses\": " << r.est_poses << ",\n"
    << "  \"unmatched\": " << r.unmatched << ",\n"
    << "  \"aligned\": " << (r.options.align ? "true" : "false") << ",\n"
    << "  \"association\": \""
    << (r.options.association.method == Association::kNearest ? "nearest" : "interpolate") << "\",\n"
    << "  \"max_dt_s\": " << num(r.options.association.max_dt_s) << "\n"
    << "}\n";
  return o.str();
}

}  // namespace eval
}  // namespace til
