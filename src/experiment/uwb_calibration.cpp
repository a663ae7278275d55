#include "toa_imu_localization/experiment/uwb_calibration.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cstdio>
#include <cmath>
#include <stdexcept>

#include "toa_imu_localization/experiment/offline_run.h"
#include "toa_imu_localization/io/json_io.h"

namespace til {
namespace pipeline {

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  const size_t n = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + long(n), v.end());
  if (v.size() % 2) return v[n];
  const double hi = v[n];
  return 0.5 * (hi + *std::max_element(v.begin(), v.begin() + long(n)));
}

// Ground-truth attitude at t: the nearer bracketing pose's (the lever arm is 9 cm; a 5 ms step in attitude moves
// the antenna by well under a millimetre).
Quat attitudeAt(const Trajectory& gt, double t) {
  auto it = std::lower_bound(gt.begin(), gt.end(), t, [](const StampedPose& s, double tt) { return s.t_s < tt; });
  if (it == gt.end()) return gt.back().q_world_body;
  if (it == gt.begin()) return it->q_world_body;
  return (t - (it - 1)->t_s < it->t_s - t) ? (it - 1)->q_world_body : it->q_world_body;
}

}  // namespace

std::map<int, RangeBiasStats> rangeBiasStats(const std::vector<RangeMeasurement>& ranges, const Trajectory& gt,
                                             const std::vector<StationConfig>& stations, const Vec3& lever,
                                             double max_gt_gap_s) {
  std::map<int, Vec3> pos;
  for (const auto& s : stations) pos[s.bs.id] = s.bs.p_in_world;
  std::map<int, std::vector<double>> err;
  for (const auto& r : ranges) {
    if (r.type != MeasurementType::kToa || !pos.count(r.bs_id) || !std::isfinite(r.range_m)) continue;
    Vec3 p;
    if (!interpolatePosition(gt, r.t_s, &p, max_gt_gap_s)) continue;
    const Vec3 antenna = p + attitudeAt(gt, r.t_s) * lever;
    err[r.bs_id].push_back(r.range_m - (antenna - pos[r.bs_id]).norm());
  }
  std::map<int, RangeBiasStats> out;
  for (auto& kv : err) {
    RangeBiasStats s;
    s.bs_id = kv.first;
    s.count = kv.second.size();
    s.median_m = median(kv.second);
    double sum = 0;
    std::vector<double> dev;
    for (double e : kv.second) {
      sum += e;
      dev.push_back(std::abs(e - s.median_m));
      s.outliers += std::abs(e - s.median_m) > 1.0;
    }
    s.mean_m = sum / double(s.count);
    s.robust_std_m = 1.4826 * median(dev);
    out[kv.first] = s;
  }
  return out;
}

std::vector<StationConfig> withRangeBiases(const std::vector<StationConfig>& stations,
                                           const std::map<int, RangeBiasStats>& stats,
                                           std::optional<double> fill_missing_m) {
  std::vector<StationConfig> out = stations;
  for (auto& s : out) {
    const auto it = stats.find(s.bs.id);
    if (it != stats.end()) s.range_bias_m = it->second.median_m;
    else if (fill_missing_m) s.range_bias_m = *fill_missing_m;
    else s.range_bias_m.reset();
  }
  return out;
}

double allanDeviation(const std::vector<double>& x, size_t m) {
  if (m == 0) return NAN;
  const size_t k = x.size() / m;
  if (k < 2) return NAN;
  std::vector<double> avg(k, 0.0);
  for (size_t i = 0; i < k; ++i) {
    for (size_t j = 0; j < m; ++j) avg[i] += x[i * m + j];
    avg[i] /= double(m);
  }
  double s = 0;
  for (size_t i = 0; i + 1 < k; ++i) s += (avg[i + 1] - avg[i]) * (avg[i + 1] - avg[i]);
  return std::sqrt(s / (2.0 * double(k - 1)));
}

ImuWhiteNoise imuWhiteNoise(const std::vector<ImuSample>& imu) {
  if (imu.size() < 100) throw std::invalid_argument("imuWhiteNoise: needs at least 100 samples, got " + std::to_string(imu.size()));
  std::vector<double> dts;
  for (size_t i = 1; i < imu.size(); ++i) dts.push_back(imu[i].t_s - imu[i - 1].t_s);
  const double dt = median(dts);
  if (!(dt > 0)) throw std::invalid_argument("imuWhiteNoise: the median sample interval is not positive");
  ImuWhiteNoise w;
  w.rate_hz = 1.0 / dt;
  const size_t m1 = std::max<size_t>(1, size_t(std::lround(1.0 / dt)));
  const size_t mmax = imu.size() / 9;
  w.tau_max_s = double(mmax) * dt;
  for (int axis = 0; axis < 6; ++axis) {
    std::vector<double> x;
    for (const auto& s : imu) x.push_back(axis < 3 ? s.gyro_radps[axis] : s.acc_mps2[axis - 3]);
    double sd = 0;
    for (size_t i = 1; i < x.size(); ++i) sd += (x[i] - x[i - 1]) * (x[i] - x[i - 1]);
    const double sigma = std::sqrt(sd / double(x.size() - 1) / 2.0);
    const double density = sigma * std::sqrt(dt);
    const double a1 = allanDeviation(x, m1);
    const double rw = allanDeviation(x, mmax) * std::sqrt(3.0 / w.tau_max_s);
    if (axis < 3) {
      w.gyro_density[axis] = density;
      w.gyro_allan_1s[axis] = a1;
      w.gyro_random_walk_bound[axis] = rw;
    } else {
      w.acc_density[axis - 3] = density;
      w.acc_allan_1s[axis - 3] = a1;
      w.acc_random_walk_bound[axis - 3] = rw;
    }
  }
  return w;
}

void calibrateUwb(const UwbCalibrationOptions& o, std::FILE* out, const std::function<void(const std::string&)>& warn) {
  if (o.missing != "mean" && o.missing != "none") throw std::invalid_argument("missing must be mean or none");
  std::optional<Vec3> lever = o.lever_arm_body_m;
  UtilUwbOptions uo;
  {
    YAML::Node root;
    try {
      root = YAML::LoadFile(o.config);
    } catch (const std::exception& e) {
      throw std::runtime_error("--config " + o.config + ": " + e.what());
    }
    if (!lever) {
      if (!root["lever_arm_body_m"]) throw std::runtime_error(o.config + ": no lever_arm_body_m (or give --lever-arm)");
      const auto v = root["lever_arm_body_m"].as<std::vector<double>>();
      if (v.size() != 3) throw std::runtime_error(o.config + ": lever_arm_body_m needs 3 numbers");
      lever = Vec3(v[0], v[1], v[2]);
    }
    if (root["offline_run"] && root["offline_run"]["groundtruth_latency_s"])
      uo.groundtruth_latency_s = root["offline_run"]["groundtruth_latency_s"].as<double>();
  }
  const UtilUwbDataset u = loadUtilUwb(o.data, uo);
  for (const auto& w : u.warnings) warn(w);
  if (u.twr.empty()) throw std::runtime_error(o.data + ": no two-way ranges (twr.csv) to calibrate the bias from");
  const auto stats = pipeline::rangeBiasStats(u.twr, u.data.groundtruth, u.anchors, *lever);
  if (stats.empty()) throw std::runtime_error(o.data + ": no range has ground truth within 50 ms");
  std::optional<double> fill;
  if (o.missing == "mean") {
    double s = 0;
    for (const auto& kv : stats) s += kv.second.median_m;
    fill = s / double(stats.size());
  }
  const auto stations = pipeline::withRangeBiases(u.anchors, stats, fill);
  std::vector<std::string> comment = {
      "UTIL UWB anchors of " + u.anchors_path + " (station id = anchor id + 1) with the two-way-ranging bias",
      "range_bias_m = median(measured - true range) from " + o.data + " (scripts/calibrate_uwb; docs/util_uwb.md),",
      "lever arm [" + std::to_string(lever->x()) + ", " + std::to_string(lever->y()) + ", " +
          std::to_string(lever->z()) + "] m."};
  for (const auto& s : stations)
    if (!stats.count(s.bs.id))
      comment.push_back("station " + std::to_string(s.bs.id) + " (anchor " + std::to_string(utilAnchorId(s.bs.id)) +
                        ") has no range in that log: " +
                        (fill ? "given the mean bias of the others" : "left without a bias"));
  writeDeployment(o.out, stations, comment);

  std::fprintf(out, "anchor  station  ranges  bias(median) [m]  mean [m]  robust std [m]  outliers>1m\n");
  Json js;
  js["data"] = o.data;
  js["lever_arm_body_m"] = jsonVec3(*lever);
  js["range_bias"] = Json::array();
  for (const auto& s : stations) {
    const auto it = stats.find(s.bs.id);
    if (it == stats.end()) {
      std::fprintf(out, "%6d  %7d  %6d  %s\n", utilAnchorId(s.bs.id), s.bs.id, 0,
                  fill ? ("(mean of the others: " + std::to_string(*fill) + ")").c_str() : "(no ranges)");
      continue;
    }
    const auto& b = it->second;
    std::fprintf(out, "%6d  %7d  %6zu  %16.4f  %8.4f  %14.4f  %11zu\n", utilAnchorId(s.bs.id), s.bs.id, b.count, b.median_m,
                b.mean_m, b.robust_std_m, b.outliers);
    js["range_bias"].push_back({{"anchor_id", utilAnchorId(s.bs.id)},
                                {"bs_id", s.bs.id},
                                {"count", b.count},
                                {"median_m", jsonNumber(b.median_m)},
                                {"mean_m", jsonNumber(b.mean_m)},
                                {"robust_std_m", jsonNumber(b.robust_std_m)},
                                {"outliers", b.outliers}});
  }
  const auto w = pipeline::imuWhiteNoise(u.data.imu);
  std::fprintf(out, "IMU at %.1f Hz (%zu samples)\n", w.rate_hz, u.data.imu.size());
  std::fprintf(out, "  gyro density x/y/z  %.3e %.3e %.3e rad/s/sqrt(Hz)  (Allan 1 s: %.3e %.3e %.3e rad/s)\n",
              w.gyro_density.x(), w.gyro_density.y(), w.gyro_density.z(), w.gyro_allan_1s.x(), w.gyro_allan_1s.y(),
              w.gyro_allan_1s.z());
  std::fprintf(out, "  acc density x/y/z   %.3e %.3e %.3e m/s^2/sqrt(Hz)  (Allan 1 s: %.3e %.3e %.3e m/s^2)\n",
              w.acc_density.x(), w.acc_density.y(), w.acc_density.z(), w.acc_allan_1s.x(), w.acc_allan_1s.y(),
              w.acc_allan_1s.z());
  std::fprintf(out, "  random walk bounds (tau %.1f s): gyro %.3e  acc %.3e\n", w.tau_max_s, w.gyro_random_walk_bound.maxCoeff(),
              w.acc_random_walk_bound.maxCoeff());
  std::fprintf(out, "  settings: gyro_noise_density: %.3e  acc_noise_density: %.3e (largest axis)\n",
              w.gyro_density.maxCoeff(), w.acc_density.maxCoeff());
  std::fprintf(out, "wrote %s\n", o.out.c_str());
  js["imu"] = {{"rate_hz", jsonNumber(w.rate_hz)},
               {"gyro_noise_density", jsonVec3(w.gyro_density)},
               {"acc_noise_density", jsonVec3(w.acc_density)},
               {"gyro_allan_1s", jsonVec3(w.gyro_allan_1s)},
               {"acc_allan_1s", jsonVec3(w.acc_allan_1s)},
               {"gyro_random_walk_bound", jsonVec3(w.gyro_random_walk_bound)},
               {"acc_random_walk_bound", jsonVec3(w.acc_random_walk_bound)},
               {"tau_max_s", jsonNumber(w.tau_max_s)}};
  if (!o.report.empty()) writeJsonFile(o.report, js);
}

}  // namespace pipeline
}  // namespace til
