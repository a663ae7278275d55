/// @file util_uwb_io.cpp
/// @brief The UTIL UWB folder readers (dataset_io.h, "UTIL UWB").
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include "text_fields.h"
#include "toa_imu_localization/io/dataset_io.h"

namespace til {

namespace fs = std::filesystem;
using namespace io_detail;

namespace {

// ------------------------------------------------------------------------------------------------ UTIL UWB

/// Throws unless t is after (strictly: IMU, ground truth) or not before (ranges) the previous stamp of the file.
void requireOrder(double t, double* prev, bool strict, const std::string& path, size_t line) {
  if (strict ? !(t > *prev) : t < *prev)
    throw DatasetError(where(path, line) + "stamp " + fmtExact(t) + " s is " + (strict ? "not after" : "before") +
                       " the previous one (" + fmtExact(*prev) + " s): the file is not sorted by time");
  *prev = t;
}

int parseAnchorId(std::string_view f, const std::string& path, size_t line) {
  int v = 0;
  const auto r = std::from_chars(f.data(), f.data() + f.size(), v);
  if (f.empty() || r.ec != std::errc() || r.ptr != f.data() + f.size() || v < 0)
    throw DatasetError(where(path, line) + "anchor id '" + std::string(f) + "' is not a non-negative integer");
  return v;
}

}  // namespace

std::vector<ImuSample> io_detail::readUtilImuCsv(TextInput src) {
  const std::string path = src.name;
  std::vector<ImuSample> out;
  double prev = -INFINITY;
  forEachDataLine(src, true, [&](const std::vector<std::string_view>& f, size_t line) {
    requireFields(f, 7, 7, path, line);
    ImuSample s;
    s.t_s = parseDouble(f[0], path, line, "timestamp");
    requireOrder(s.t_s, &prev, true, path, line);
    for (int i = 0; i < 3; ++i) s.acc_mps2[i] = parseDouble(f[1 + i], path, line, "accel value");
    for (int i = 0; i < 3; ++i) s.gyro_radps[i] = parseDouble(f[4 + i], path, line, "gyro value");
    out.push_back(s);
  });
  if (out.empty()) throw DatasetError(path + ": no IMU samples");
  return out;
}

Trajectory io_detail::readUtilGroundTruthCsv(TextInput src, double latency_s) {
  const std::string path = src.name;
  if (!std::isfinite(latency_s)) throw DatasetError(path + ": ground-truth latency is not finite");
  Trajectory out;
  double prev = -INFINITY;
  forEachDataLine(src, true, [&](const std::vector<std::string_view>& f, size_t line) {
    requireFields(f, 8, 8, path, line);
    StampedPose p;
    p.t_s = parseDouble(f[0], path, line, "timestamp");
    requireOrder(p.t_s, &prev, true, path, line);
    p.t_s -= latency_s;
    for (int i = 0; i < 3; ++i) p.p_body_in_world[i] = parseDouble(f[1 + i], path, line, "position");
    double q[4];  // x y z w
    for (int i = 0; i < 4; ++i) q[i] = parseDouble(f[4 + i], path, line, "quaternion");
    p.q_world_body = makeUnitQuat(q[3], q[0], q[1], q[2], path, line);
    out.push_back(p);
  });
  if (out.empty()) throw DatasetError(path + ": no ground-truth poses");
  return out;
}

bool isUtilUwbFolder(const std::string& dir) {
  const fs::path d(dir);
  // The ground truth is optional (a user's own flight has none): IMU, anchors and ranges make the layout.
  return fs::is_directory(d) && fs::is_regular_file(d / "imu.csv") && fs::is_regular_file(d / "anchors.csv") &&
         (fs::is_regular_file(d / "twr.csv") || fs::is_regular_file(d / "tdoa.csv") ||
          fs::is_regular_file(d / "gt_pose.csv"));
}

std::string utilUwbSettingsFile(const std::string& dir) {
  return fs::is_regular_file(fs::path(dir) / "twr.csv") ? "util_uwb.yaml" : "util_uwb_tdoa.yaml";
}

std::vector<StationConfig> readUtilAnchorsCsv(const std::string& path) {
  return withFile(path, [](TextInput in) { return readUtilAnchorsCsv(in); });
}

std::vector<StationConfig> readUtilAnchorsCsv(TextInput src) {
  const std::string path = src.name;
  std::vector<StationConfig> out;
  forEachDataLine(src, true, [&](const std::vector<std::string_view>& f, size_t line) {
    requireFields(f, 4, 8, path, line);  // the orientation columns are optional (not needed for ranging)
    StationConfig s;
    const int a = parseAnchorId(f[0], path, line);
    s.bs.id = utilStationId(a);
    for (const auto& o : out)
      if (o.bs.id == s.bs.id) throw DatasetError(where(path, line) + "anchor " + std::to_string(a) + " listed twice");
    for (int i = 0; i < 3; ++i) s.bs.p_in_world[i] = parseDouble(f[1 + i], path, line, "anchor position");
    for (size_t i = 4; i < f.size(); ++i) parseDouble(f[i], path, line, "anchor orientation");
    s.prs_id = s.bs.id;  // unused by UWB; distinct, so that the deployment checks hold
    s.comb_offset = 0;
    out.push_back(s);
  });
  if (out.empty()) throw DatasetError(path + ": no anchors");
  std::sort(out.begin(), out.end(), [](const StationConfig& a, const StationConfig& b) { return a.bs.id < b.bs.id; });
  const auto problems = stationProblems(out, kMaxPrsCombSize, [&](size_t i) {
    return path + ": anchor " + std::to_string(utilAnchorId(out[i].bs.id)) + ": ";
  });
  if (!problems.empty()) throw DatasetError(problems.front());
  return out;
}

UtilUwbDataset loadUtilUwb(const std::string& dir, const UtilUwbOptions& opt) {
  if (!fs::is_directory(dir)) throw DatasetError(dir + ": not a directory");
  const fs::path d(dir);
  const TextOpener open = [&d](const std::string& name) -> std::unique_ptr<std::istream> {
    const fs::path p = d / name;
    if (!fs::is_regular_file(p)) return nullptr;
    auto f = std::make_unique<std::ifstream>(p);
    if (!*f) throw DatasetError(p.string() + ": cannot open for reading");
    return f;
  };
  return readUtilUwb(open, dir, opt);
}

UtilUwbDataset readUtilUwb(const TextOpener& open, const std::string& dir, const UtilUwbOptions& opt) {
  if (!(opt.range_sigma_m > 0.0) || !std::isfinite(opt.range_sigma_m))
    throw DatasetError(dir + ": range sigma must be positive and finite");
  const fs::path d(dir);
  const auto path = [&d](const char* name) { return (d / name).string(); };
  const auto imu = open("imu.csv"), anchors = open("anchors.csv");
  for (const auto* f : {&imu, &anchors})
    if (!*f) throw DatasetError(path(f == &imu ? "imu.csv" : "anchors.csv") + ": missing (a UTIL UWB folder needs this file)");
  const auto twr = open("twr.csv"), tdoa = open("tdoa.csv"), gt = open("gt_pose.csv"), tof = open("tof.csv");
  const bool have_twr = bool(twr), have_tdoa = bool(tdoa);
  if (!have_twr && !have_tdoa) throw DatasetError(path("twr.csv") + ": missing, and so is tdoa.csv (a UTIL UWB "
                                                  "folder needs one of them)");
  UtilUwbDataset u;
  u.data.imu_path = path("imu.csv");
  u.anchors_path = path("anchors.csv");
  u.data.imu = readUtilImuCsv(TextInput{*imu, u.data.imu_path});
  if (gt) {
    u.data.groundtruth_path = path("gt_pose.csv");
    u.data.groundtruth = readUtilGroundTruthCsv(TextInput{*gt, u.data.groundtruth_path}, opt.groundtruth_latency_s);
  }
  u.anchors = readUtilAnchorsCsv(TextInput{*anchors, u.anchors_path});
  std::set<int> known;
  for (const auto& a : u.anchors) known.insert(a.bs.id);
  auto skip = [&](const std::string& reason, const std::string& path, size_t line, int anchor) {
    if (++u.skipped[reason] <= 5)
      u.warnings.push_back(where(path, line) + "anchor " + std::to_string(anchor) + " is not in " + u.anchors_path +
                           ": row dropped (" + reason + ")");
  };
  if (have_twr) {
    u.twr_path = path("twr.csv");
    double prev = -INFINITY;
    forEachDataLine(TextInput{*twr, u.twr_path}, true, [&](const std::vector<std::string_view>& f, size_t line) {
      requireFields(f, 3, 3, u.twr_path, line);
      RangeMeasurement r;
      r.t_s = parseDouble(f[0], u.twr_path, line, "timestamp");
      requireOrder(r.t_s, &prev, false, u.twr_path, line);
      const int a = parseAnchorId(f[1], u.twr_path, line);
      r.range_m = parseDouble(f[2], u.twr_path, line, "range");
      if (!known.count(utilStationId(a))) return skip("twr_unknown_anchor", u.twr_path, line, a);
      r.type = MeasurementType::kToa;
      r.bs_id = utilStationId(a);
      r.sigma_m = opt.range_sigma_m;
      r.true_range_m = NAN;
      u.twr.push_back(r);
    });
  }
  if (tof) {
    u.data.heights_path = path("tof.csv");
    const std::string& path = u.data.heights_path;
    double prev = -INFINITY;
    forEachDataLine(TextInput{*tof, path}, true, [&](const std::vector<std::string_view>& f, size_t line) {
      requireFields(f, 1, 2, path, line);
      HeightMeasurement h;
      h.t_s = parseDouble(f[0], path, line, "timestamp");
      requireOrder(h.t_s, &prev, false, path, line);
      h.sigma_m = opt.tof_sigma_m;
      bool ok = f.size() == 2;
      if (ok) {
        try {
          h.range_m = parseDouble(f[1], path, line, "range");
        } catch (const DatasetError&) {
          ok = false;
        }
      }
      if (!ok || !std::isfinite(h.range_m) || h.range_m < 0.0) {
        if (++u.skipped["tof_invalid"] <= 5)
          u.warnings.push_back(where(path, line) + "downward range absent, negative or not a number: row dropped (tof_invalid)");
        return;
      }
      u.data.heights.push_back(h);
    });
  }
  if (have_tdoa) {
    u.tdoa_path = path("tdoa.csv");
    double prev = -INFINITY;
    forEachDataLine(TextInput{*tdoa, u.tdoa_path}, true, [&](const std::vector<std::string_view>& f, size_t line) {
      requireFields(f, 4, 4, u.tdoa_path, line);
      RangeMeasurement r;
      r.t_s = parseDouble(f[0], u.tdoa_path, line, "timestamp");
      requireOrder(r.t_s, &prev, false, u.tdoa_path, line);
      const int a = parseAnchorId(f[1], u.tdoa_path, line), b = parseAnchorId(f[2], u.tdoa_path, line);
      if (a == b) throw DatasetError(where(u.tdoa_path, line) + "idA = idB = " + std::to_string(a));
      r.range_m = parseDouble(f[3], u.tdoa_path, line, "tdoa");
      for (int x : {a, b})
        if (!known.count(utilStationId(x))) return skip("tdoa_unknown_anchor", u.tdoa_path, line, x);
      r.type = MeasurementType::kTdoa;  // UTIL: tdoa = d_B - d_A, i.e. d_bs - d_ref
      r.bs_id = utilStationId(b);
      r.ref_bs_id = utilStationId(a);
      r.sigma_m = opt.range_sigma_m;
      r.true_range_m = NAN;
      u.tdoa.push_back(r);
    });
  }
  return u;
}

}  // namespace til
