/// @file metrics.cpp
/// @brief ATE / RPE after Sturm et al., "A Benchmark for the Evaluation of RGB-D SLAM Systems", IROS 2012
/// (eqs. for E_i = (Q_i^-1 Q_{i+D})^-1 (P_i^-1 P_{i+D}) and ATE F_i = Q_i^-1 S P_i), rigid alignment after Umeyama,
/// "Least-squares estimation of transformation parameters between two point patterns", TPAMI 1991 (eqs. 34-42,
/// with c = 1).
#include "toa_imu_localization/eval/metrics.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "toa_imu_localization/common/so3.h"
#include "toa_imu_localization/eval/statistics.h"

namespace til {
namespace eval {

namespace {

constexpr double kRadToDeg = 180.0 / M_PI;
// Slack when looking for "the first pose at least delta_s later": absolute EuRoC stamps (~1.4e9 s) carry ~2.4e-7 s
// of double rounding, so a nominal 1 s step may come out 1e-7 s short; 1e-6 s is above that and far below any rate.
constexpr double kStampSlack_s = 1e-6;

void validate(const Trajectory& tr, const char* name) {
  if (tr.empty()) throw std::invalid_argument(std::string(name) + " trajectory is empty");
  for (size_t i = 1; i < tr.size(); ++i) {
    if (tr[i].t_s == tr[i - 1].t_s) {
      std::ostringstream s;
      s.precision(17);
      s << name << " trajectory has a duplicated stamp " << tr[i].t_s << " s at poses " << i - 1 << " and " << i;
      throw std::invalid_argument(s.str());
    }
    if (!(tr[i].t_s > tr[i - 1].t_s)) {
      std::ostringstream s;
      s.precision(17);
      s << name << " trajectory is not sorted by time: pose " << i << " (" << tr[i].t_s << " s) comes after pose "
        << i - 1 << " (" << tr[i - 1].t_s << " s)";
      throw std::invalid_argument(s.str());
    }
  }
}

double wrapPi(double a) { return std::atan2(std::sin(a), std::cos(a)); }

double rmsOf(double sum_sq, size_t n) { return n ? std::sqrt(sum_sq / static_cast<double>(n)) : std::nan(""); }

/// Sturm et al. (2012) relative error E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j); Q = ground truth, P = estimate.
/// Returns (|translation(E)|, |angle(E)|) like evo's RPE `trans_part` and `angle_deg` relations.
std::pair<double, double> relativeError(const PosePair& a, const PosePair& b) {
  const Mat3 Rq_i = a.gt.q_world_body.toRotationMatrix(), Rq_j = b.gt.q_world_body.toRotationMatrix();
  const Mat3 Rp_i = a.est.q_world_body.toRotationMatrix(), Rp_j = b.est.q_world_body.toRotationMatrix();
  const Mat3 Rq = Rq_i.transpose() * Rq_j;
  const Vec3 tq = Rq_i.transpose() * (b.gt.p_body_in_world - a.gt.p_body_in_world);
  const Mat3 Rp = Rp_i.transpose() * Rp_j;
  const Vec3 tp = Rp_i.transpose() * (b.est.p_body_in_world - a.est.p_body_in_world);
  const Mat3 RE = Rq.transpose() * Rp;
  const Vec3 tE = Rq.transpose() * (tp - tq);
  return {tE.norm(), so3::Log(RE).norm()};
}

}  // namespace

std::vector<PosePair> associate(const Trajectory& est, const Trajectory& gt, const AssociationOptions& opt) {
  validate(est, "estimate");
  validate(gt, "ground truth");
  if (!(opt.max_dt_s >= 0.0)) throw std::invalid_argument("associate: max_dt_s must be >= 0");
  std::vector<PosePair> out;
  out.reserve(est.size());
  const auto byTime = [](const StampedPose& p, double t) { return p.t_s < t; };
  for (const StampedPose& e : est) {
    const auto it = std::lower_bound(gt.begin(), gt.end(), e.t_s, byTime);  // first gt with t >= e.t
    const size_t i1 = static_cast<size_t>(it - gt.begin());
    PosePair pp;
    pp.t_s = e.t_s;
    pp.est = e;
    if (opt.method == Association::kNearest) {
      size_t best = i1;
      if (i1 == gt.size() || (i1 > 0 && e.t_s - gt[i1 - 1].t_s <= gt[i1].t_s - e.t_s)) best = i1 - 1;
      if (std::abs(gt[best].t_s - e.t_s) > opt.max_dt_s) continue;
      pp.gt = gt[best];
    } else {
      if (i1 < gt.size() && gt[i1].t_s == e.t_s) {
        pp.gt = gt[i1];
      } else {
        // No extrapolation; both bracketing samples must be within max_dt_s (no bridging of gaps).
        if (i1 == 0 || i1 == gt.size()) continue;
        const StampedPose& g0 = gt[i1 - 1];
        const StampedPose& g1 = gt[i1];
        if (e.t_s - g0.t_s > opt.max_dt_s || g1.t_s - e.t_s > opt.max_dt_s) continue;
        const double alpha = (e.t_s - g0.t_s) / (g1.t_s - g0.t_s);
        pp.gt.t_s = e.t_s;
        pp.gt.p_body_in_world = (1.0 - alpha) * g0.p_body_in_world + alpha * g1.p_body_in_world;
        pp.gt.q_world_body = g0.q_world_body.slerp(alpha, g1.q_world_body).normalized();
      }
    }
    out.push_back(pp);
  }
  if (out.empty()) {
    std::ostringstream s;
    s.precision(15);
    s << "associate: no estimate pose has ground truth within max_dt " << opt.max_dt_s << " s (estimate spans ["
      << est.front().t_s << ", " << est.back().t_s << "] s, ground truth [" << gt.front().t_s << ", "
      << gt.back().t_s << "] s): the trajectories do not overlap in time";
    throw std::invalid_argument(s.str());
  }
  return out;
}

std::vector<PosePair> associateOrNone(const Trajectory& est, const Trajectory& gt, const AssociationOptions& opt) {
  if (est.empty() || gt.empty()) return {};
  try {
    return associate(est, gt, opt);
  } catch (const std::invalid_argument&) {
    return {};
  }
}

PositionErrors positionErrorsOrNan(const Trajectory& est, const Trajectory& gt, const AssociationOptions& opt) {
  const auto pairs = associateOrNone(est, gt, opt);
  if (pairs.empty()) {
    PositionErrors e;
    e.ate_rmse_m = e.max_m = NAN;
    return e;
  }
  return positionErrors(pairs);
}

PositionErrors positionErrors(const std::vector<PosePair>& pairs) {
  if (pairs.empty()) throw std::invalid_argument("positionErrors: no pose pairs");
  PositionErrors r;
  r.count = pairs.size();
  std::vector<double> norms, horizontal, vertical;
  norms.reserve(pairs.size());
  Vec3 sum_sq = Vec3::Zero();
  double sum = 0.0;
  for (const PosePair& p : pairs) {
    const Vec3 e = p.est.p_body_in_world - p.gt.p_body_in_world;
    sum_sq += e.cwiseAbs2();
    norms.push_back(e.norm());
    horizontal.push_back(e.head<2>().norm());
    vertical.push_back(std::abs(e.z()));
    sum += norms.back();
    r.max_m = std::max(r.max_m, norms.back());
  }
  const double n = static_cast<double>(pairs.size());
  r.rmse_xyz_m = (sum_sq / n).cwiseSqrt();
  r.ate_rmse_m = std::sqrt(sum_sq.sum() / n);
  r.mean_m = sum / n;
  std::sort(norms.begin(), norms.end());
  const size_t m = norms.size() / 2;
  r.median_m = norms.size() % 2 ? norms[m] : 0.5 * (norms[m - 1] + norms[m]);
  for (auto* hv : {&horizontal, &vertical}) std::sort(hv->begin(), hv->end());
  r.horizontal_m = {nearestRank(horizontal, 0.5), nearestRank(horizontal, 0.8), nearestRank(horizontal, 0.9)};
  r.vertical_m = {nearestRank(vertical, 0.5), nearestRank(vertical, 0.8), nearestRank(vertical, 0.9)};
  return r;
}

RotationErrors rotationErrors(const std::vector<PosePair>& pairs) {
  if (pairs.empty()) throw std::invalid_argument("rotationErrors: no pose pairs");
  RotationErrors r;
  double ss = 0.0, ss_tilt = 0.0, ss_yaw = 0.0;
  for (const PosePair& p : pairs) {
    const Mat3 Rg = p.gt.q_world_body.toRotationMatrix(), Re = p.est.q_world_body.toRotationMatrix();
    const double ang = so3::Log(Rg.transpose() * Re).norm();
    // Split of the world-frame error E = R_est R_gt^T, independent of how the body axes are mounted (EuRoC's IMU has
    // x up, so body-axis conventions such as ZYX yaw are near gimbal lock there):
    // tilt = angle between the world vertical seen in the two body frames (R^T e_z: what gravity observes), via
    // atan2 (acos loses precision near 0); yaw = twist of E about the world z axis (swing-twist, 2 atan2(q_z, q_w)).
    const Vec3 zg = Rg.transpose().col(2), ze = Re.transpose().col(2);
    const double tilt = std::atan2(zg.cross(ze).norm(), zg.dot(ze));
    const Quat qE(Re * Rg.transpose());
    const double yaw = wrapPi(2.0 * std::atan2(qE.z(), qE.w()));
    ss += ang * ang;
    ss_tilt += tilt * tilt;
    ss_yaw += yaw * yaw;
    r.max_deg = std::max(r.max_deg, ang * kRadToDeg);
  }
  r.rmse_deg = rmsOf(ss, pairs.size()) * kRadToDeg;
  r.rmse_roll_pitch_deg = rmsOf(ss_tilt, pairs.size()) * kRadToDeg;
  r.rmse_yaw_deg = rmsOf(ss_yaw, pairs.size()) * kRadToDeg;
  return r;
}

RelativeErrors relativeErrorsByCount(const std::vector<PosePair>& pairs, int delta_pairs) {
  if (delta_pairs < 1) throw std::invalid_argument("relativeErrorsByCount: delta_pairs must be >= 1");
  RelativeErrors r;
  double st = 0.0, sr = 0.0;
  const size_t d = static_cast<size_t>(delta_pairs);
  for (size_t i = 0; i + d < pairs.size(); ++i) {
    const auto [et, er] = relativeError(pairs[i], pairs[i + d]);
    st += et * et;
    sr += er * er;
    ++r.count;
  }
  r.rmse_trans_m = rmsOf(st, r.count);
  r.rmse_rot_deg = rmsOf(sr, r.count) * kRadToDeg;
  return r;
}

RelativeErrors relativeErrorsByTime(const std::vector<PosePair>& pairs, double delta_s) {
  if (!(delta_s > 0.0)) throw std::invalid_argument("relativeErrorsByTime: delta_s must be > 0");
  RelativeErrors r;
  double st = 0.0, sr = 0.0;
  size_t j = 0;
  for (size_t i = 0; i < pairs.size(); ++i) {
    j = std::max(j, i + 1);
    while (j < pairs.size() && pairs[j].t_s - pairs[i].t_s < delta_s - kStampSlack_s) ++j;
    if (j >= pairs.size()) break;
    const auto [et, er] = relativeError(pairs[i], pairs[j]);
    st += et * et;
    sr += er * er;
    ++r.count;
  }
  r.rmse_trans_m = rmsOf(st, r.count);
  r.rmse_rot_deg = rmsOf(sr, r.count) * kRadToDeg;
  return r;
}

RigidTransform umeyamaAlignment(const std::vector<PosePair>& pairs) {
  if (pairs.size() < 3) throw std::invalid_argument("umeyamaAlignment: need at least 3 pose pairs");
  const double n = static_cast<double>(pairs.size());
  Vec3 mu_e = Vec3::Zero(), mu_g = Vec3::Zero();
  for (const PosePair& p : pairs) {
    mu_e += p.est.p_body_in_world;
    mu_g += p.gt.p_body_in_world;
  }
  mu_e /= n;
  mu_g /= n;
  // Umeyama (1991) eq. 38: Sigma = 1/n sum (y - mu_y)(x - mu_x)^T with x = estimate, y = ground truth.
  Mat3 sigma = Mat3::Zero();
  for (const PosePair& p : pairs) sigma += (p.gt.p_body_in_world - mu_g) * (p.est.p_body_in_world - mu_e).transpose();
  sigma /= n;
  const Eigen::JacobiSVD<Mat3> svd(sigma, Eigen::ComputeFullU | Eigen::ComputeFullV);
  // Eq. 39/43: S = diag(1, 1, -1) when det(U) det(V) < 0 (a reflection would fit better than any rotation).
  Mat3 S = Mat3::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0.0) S(2, 2) = -1.0;
  RigidTransform T;
  T.R_gt_est = svd.matrixU() * S * svd.matrixV().transpose();
  T.t_gt_est = mu_g - T.R_gt_est * mu_e;  // eq. 41 with c = 1
  return T;
}

std::vector<PosePair> applyTransform(const std::vector<PosePair>& pairs, const RigidTransform& T) {
  std::vector<PosePair> out = pairs;
  const Quat q(T.R_gt_est);
  for (PosePair& p : out) {
    p.est.p_body_in_world = T.R_gt_est * p.est.p_body_in_world + T.t_gt_est;
    p.est.q_world_body = (q * p.est.q_world_body).normalized();
  }
  return out;
}

std::vector<PosePair> alignSE3(const std::vector<PosePair>& pairs) {
  return applyTransform(pairs, umeyamaAlignment(pairs));
}

std::optional<std::pair<double, double>> airborneSpan(const Trajectory& gt, double height_m, double floor_window_s) {
  if (gt.empty()) return std::nullopt;
  std::vector<double> z;
  for (const auto& p : gt)
    if (p.t_s <= gt.front().t_s + floor_window_s) z.push_back(p.p_body_in_world.z());
  std::nth_element(z.begin(), z.begin() + long(z.size() / 2), z.end());
  const double limit = z[z.size() / 2] + height_m;
  std::optional<std::pair<double, double>> span;
  for (const auto& p : gt)
    if (p.p_body_in_world.z() > limit) {
      if (!span) span = std::make_pair(p.t_s, p.t_s);
      span->second = p.t_s;
    }
  return span;
}

Trajectory within(const Trajectory& traj, double t0, double t1) {
  Trajectory out;
  for (const auto& p : traj)
    if (p.t_s >= t0 && p.t_s <= t1) out.push_back(p);
  return out;
}

}  // namespace eval
}  // namespace til
