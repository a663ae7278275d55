#include "toa_imu_localization/estimation/range_fix.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

namespace til {
namespace baseline {

namespace {

struct Row {
  Vec3 a, b;      // station, reference station (TDOA)
  bool tdoa;
  double z, sigma;
  int id_a = 0, id_b = 0;
};

double predict(const Row& r, const Vec3& p, Vec3* grad) {
  const Vec3 da = p - r.a;
  const double na = std::max(da.norm(), 1e-9);
  *grad = da / na;
  if (!r.tdoa) return na;
  const Vec3 db = p - r.b;
  const double nb = std::max(db.norm(), 1e-9);
  *grad -= db / nb;
  return na - nb;
}

// The row of one measurement (false: a type the fix does not use, an unknown station, or no value).
bool rowOf(const RangeMeasurement& r, const std::map<int, Vec3>& bs, Row* row) {
  if (!std::isfinite(r.range_m) || !(r.sigma_m > 0.0)) return false;
  const auto a = bs.find(r.bs_id);
  if (a == bs.end()) return false;
  if (r.type == MeasurementType::kToa || r.type == MeasurementType::kRtt) {
    *row = {a->second, Vec3::Zero(), false, r.range_m, r.sigma_m, r.bs_id, 0};
    return true;
  }
  if (r.type != MeasurementType::kTdoa) return false;
  const auto b = bs.find(r.ref_bs_id);
  if (b == bs.end() || r.ref_bs_id == r.bs_id) return false;
  *row = {a->second, b->second, true, r.range_m, r.sigma_m, r.bs_id, r.ref_bs_id};
  return true;
}

struct Solution {
  Vec3 p;
  double cost = std::numeric_limits<double>::infinity();
  Mat3 info = Mat3::Zero();
};

Solution solveFrom(const std::vector<Row>& rows, Vec3 p, const RangeFixParams& prm) {
  Solution s;
  const double c2 = prm.cauchy_c * prm.cauchy_c;
  for (int it = 0; it < prm.max_iterations; ++it) {
    Mat3 H = Mat3::Zero();
    Vec3 g = Vec3::Zero();
    for (const auto& r : rows) {
      Vec3 J;
      const double e = (r.z - predict(r, p, &J)) / r.sigma;
      const double w = 1.0 / (1.0 + e * e / c2);  // Cauchy IRLS weight
      H += w * J * J.transpose() / (r.sigma * r.sigma);
      g += w * J * e / r.sigma;
    }
    const Eigen::LDLT<Mat3> ldlt(H + 1e-9 * Mat3::Identity());
    Vec3 dp = ldlt.solve(g);
    if (!dp.allFinite()) break;
    if (dp.norm() > prm.max_step_m) dp *= prm.max_step_m / dp.norm();
    p += dp;
    if (dp.norm() < prm.tol_m) break;
  }
  s.p = p;
  s.cost = 0.0;
  for (const auto& r : rows) {
    Vec3 J;
    const double e = (r.z - predict(r, p, &J)) / r.sigma;
    const double w = 1.0 / (1.0 + e * e / c2);
    s.cost += 0.5 * c2 * std::log1p(e * e / c2);  // the Cauchy loss
    s.info += w * J * J.transpose() / (r.sigma * r.sigma);
  }
  return s;
}

}  // namespace

RangeFix fixPosition(const std::vector<RangeMeasurement>& ranges, const std::map<int, Vec3>& bs,
                     const RangeFixParams& prm) {
  RangeFix f;
  std::vector<Row> rows;
  std::set<int> ids;
  for (const auto& r : ranges) {
    Row row;
    if (!rowOf(r, bs, &row)) continue;
    rows.push_back(row);
    ids.insert(row.id_a);
    if (row.tdoa) ids.insert(row.id_b);
  }
  f.used = rows.size();
  if (int(ids.size()) < prm.min_stations || rows.size() < 4) {
    f.problem = "the ranges involve " + std::to_string(ids.size()) + " stations in " + std::to_string(rows.size()) +
                " measurements (need " + std::to_string(prm.min_stations) + " stations)";
    return f;
  }
  // Starting points: the stations' centroid, and the centroid moved halfway to each station (a TDOA cost has
  // local minima behind the stations; one of these starts lies in the basin of the solution).
  Vec3 centroid = Vec3::Zero();
  for (const int id : ids) centroid += bs.at(id);
  centroid /= double(ids.size());
  std::vector<Vec3> starts = {centroid};
  for (const int id : ids) starts.push_back(0.5 * (centroid + bs.at(id)));
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const int id : ids) lo = lo.cwiseMin(bs.at(id)), hi = hi.cwiseMax(bs.at(id));
  auto inBox = [&](const Vec3& p) {
    return prm.box_margin_m < 0.0 || ((p - lo).minCoeff() >= -prm.box_margin_m && (hi - p).minCoeff() >= -prm.box_margin_m);
  };
  Solution best;
  for (const auto& s0 : starts) {
    const Solution s = solveFrom(rows, s0, prm);
    if (s.p.allFinite() && inBox(s.p) && s.cost < best.cost) best = s;
  }
  if (!std::isfinite(best.cost)) {
    f.problem = "no solution within the stations' box (+" + std::to_string(prm.box_margin_m) + " m)";
    return f;
  }
  const Eigen::LDLT<Mat3> ldlt(best.info);
  if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0.0)) {
    f.problem = "the geometry does not fix the position (singular normal matrix)";
    return f;
  }
  f.p = best.p;
  f.covariance = ldlt.solve(Mat3::Identity());
  double se = 0.0;
  std::vector<double> az;
  for (const auto& r : rows) {
    Vec3 J;
    const double e = r.z - predict(r, f.p, &J);
    az.push_back(std::abs(e) / r.sigma);
    for (const int id : {r.id_a, r.id_b})
      if (id != 0) {
        ++f.per_station[id].first;
        f.per_station[id].second += std::abs(e) > prm.inlier_sigmas * r.sigma;
      }
    if (std::abs(e) <= prm.inlier_sigmas * r.sigma) {
      ++f.inliers;
      se += e * e;
    }
  }
  f.rms_inlier_m = f.inliers ? std::sqrt(se / double(f.inliers)) : 0.0;
  std::nth_element(az.begin(), az.begin() + long(az.size() / 2), az.end());
  f.robust_scale = 1.4826 * az[az.size() / 2];  // the MAD's consistency factor for Gaussian errors
  f.covariance *= std::max(1.0, f.robust_scale * f.robust_scale);
  if (f.robust_scale > prm.max_robust_scale) {
    f.problem = "the measurements disagree: robust scale " + std::to_string(f.robust_scale) + " sigma at the best fix";
    return f;
  }
  if (2 * f.inliers < rows.size()) {
    f.problem = "only " + std::to_string(f.inliers) + " of " + std::to_string(rows.size()) +
                " measurements within " + std::to_string(prm.inlier_sigmas) + " sigmas of the best fix";
    return f;
  }
  f.ok = true;
  return f;
}

int findFaultyStation(const std::vector<RangeMeasurement>& ranges, const std::map<int, Vec3>& bs, const RangeFix& fix,
                      RangeFix* without, const RangeFixParams& p, double max_outlier_share) {
  if (!(fix.used > 0)) return 0;
  const double share = 1.0 - double(fix.inliers) / double(fix.used);
  if (share <= max_outlier_share) return 0;
  int best = 0;
  double best_share = share;
  for (const auto& kv : bs) {
    std::vector<RangeMeasurement> rest;
    for (const auto& r : ranges)
      if (r.bs_id != kv.first && !(r.type == MeasurementType::kTdoa && r.ref_bs_id == kv.first)) rest.push_back(r);
    if (rest.size() == ranges.size()) continue;  // the station has no measurement here
    const RangeFix f = fixPosition(rest, bs, p);
    if (!f.ok || f.used == 0) continue;
    const double s = 1.0 - double(f.inliers) / double(f.used);
    if (s < best_share) {
      best_share = s;
      best = kv.first;
      if (without) *without = f;
    }
  }
  return best != 0 && best_share <= share / 3.0 && best_share <= max_outlier_share ? best : 0;
}

double rangeResidual(const RangeMeasurement& r, const std::map<int, Vec3>& bs, const Vec3& p) {
  Row row;
  if (!rowOf(r, bs, &row)) return std::numeric_limits<double>::quiet_NaN();
  Vec3 J;
  return row.z - predict(row, p, &J);
}

}  // namespace baseline
}  // namespace til
