#include "toa_imu_localization/experiment/uwb_calibration.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "toa_imu_localization/experiment/offline_run.h"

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

}  // namespace pipeline
}  // namespace til
