#include "toa_imu_localization/eval/range_geometry.h"

#include <cmath>

#include <Eigen/Dense>

namespace til {
namespace eval {

std::optional<RangeGeometry> rangeGeometry(const Vec3& p, const std::vector<Vec3>& stations,
                                           const std::vector<double>& errors_m, const std::vector<double>& sigmas_m) {
  const size_t n = stations.size();
  if (n < 3 || errors_m.size() != n || (!sigmas_m.empty() && sigmas_m.size() != n)) return std::nullopt;
  Eigen::Matrix3d ntn = Eigen::Matrix3d::Zero(), hth = Eigen::Matrix3d::Zero();
  Vec3 rhs = Vec3::Zero();
  for (size_t i = 0; i < n; ++i) {
    const Vec3 d = p - stations[i];
    const double len = d.norm();
    if (!(len > 1e-9) || !std::isfinite(errors_m[i])) return std::nullopt;
    const double s = sigmas_m.empty() ? 1.0 : sigmas_m[i];
    if (!(s > 0.0) || !std::isfinite(s)) return std::nullopt;
    const Vec3 u = d / len;
    ntn += u * u.transpose() / (s * s);
    hth += u * u.transpose();
    rhs += u * errors_m[i] / (s * s);
  }
  // Singular to working precision: the smallest eigenvalue against the largest (both matrices are PSD).
  for (const Eigen::Matrix3d* m : {&ntn, &hth}) {
    const Vec3 ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(*m, Eigen::EigenvaluesOnly).eigenvalues();
    if (!(ev(0) > 1e-12 * ev(2))) return std::nullopt;
  }
  RangeGeometry g;
  g.offset_m = ntn.ldlt().solve(rhs);
  g.dop = hth.inverse().diagonal().cwiseSqrt();
  return g;
}

}  // namespace eval
}  // namespace til
