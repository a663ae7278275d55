#include "toa_imu_localization/pipeline/run_report.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <numeric>
#include <sstream>

#include "toa_imu_localization/common/dataset_io.h"
#include "toa_imu_localization/eval/metrics.h"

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
std::string v3(const Vec3& v) {
  std::ostringstream os;
  os << std::setprecision(9) << "[" << v.x() << ", " << v.y() << ", " << v.z() << "]";
  return os.str();
}
}  // namespace

RunSummary summarize(const RunRecord& rec) {
  RunSummary s;
  s.has_ate = ate(rec.smoothed, rec.groundtruth, &s.ate_smoothed_m, &s.rmse_xyz_smoothed_m, &s.pairs_smoothed) &&
              ate(rec.online, rec.groundtruth, &s.ate_online_m, &s.rmse_xyz_online_m, &s.pairs_online);
  std::vector<double> v = rec.update_ms;
  if (!v.empty()) {
    s.timing_mean_ms = std::accumulate(v.begin(), v.end(), 0.0) / double(v.size());
    std::sort(v.begin(), v.end());
    s.timing_median_ms = v[v.size() / 2];
    s.timing_p95_ms = v[std::min(v.size() - 1, size_t(0.95 * double(v.size())))];
    s.timing_max_ms = v.back();
  }
  return s;
}

RunSummary writeRunReport(const std::string& dir, const RunRecord& rec) {
  std::filesystem::create_directories(dir);
  writeTum(dir + "/smoothed_tum.txt", rec.smoothed);
  writeTum(dir + "/online_tum.txt", rec.online);
  if (!rec.groundtruth.empty()) writeTum(dir + "/groundtruth_tum.txt", rec.groundtruth);
  const RunSummary s = summarize(rec);
  {
    std::ofstream t(dir + "/timing.json");
    if (!t) throw DatasetError("cannot write " + dir + "/timing.json");
    t << std::setprecision(6) << "{\"per_update_ms\": [";
    for (size_t i = 0; i < rec.update_ms.size(); ++i) t << (i ? ", " : "") << rec.update_ms[i];
    t << "]}\n";
  }
  std::ofstream js(dir + "/metrics.json");
  if (!js) throw DatasetError("cannot write " + dir + "/metrics.json");
  js << std::setprecision(9) << "{\n";
  if (s.has_ate) {
    js << "  \"ate_smoothed_m\": " << s.ate_smoothed_m << ",\n  \"ate_online_m\": " << s.ate_online_m << ",\n";
    js << "  \"rmse_xyz_smoothed_m\": " << v3(s.rmse_xyz_smoothed_m) << ",\n  \"rmse_xyz_online_m\": "
       << v3(s.rmse_xyz_online_m) << ",\n";
  }
  js << "  \"num_nodes\": " << rec.smoothed.size() << ",\n";
  js << "  \"timing_ms\": {\"mean\": " << s.timing_mean_ms << ", \"median\": " << s.timing_median_ms
     << ", \"p95\": " << s.timing_p95_ms << ", \"max\": " << s.timing_max_ms << "},\n";
  js << "  \"rejected_inputs\": {";
  size_t i = 0;
  for (const auto& kv : rec.rejected) js << (i++ ? ", " : "") << "\"" << kv.first << "\": " << kv.second;
  js << "},\n  \"run\": {";
  i = 0;
  for (const auto& kv : rec.extra) js << (i++ ? ", " : "") << "\"" << kv.first << "\": " << kv.second;
  js << "}\n}\n";
  return s;
}

}  // namespace pipeline
}  // namespace til
