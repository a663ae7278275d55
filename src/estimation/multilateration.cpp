#include "toa_imu_localization/estimation/multilateration.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/QR>
#include <set>

namespace til {
namespace baseline {

namespace {
MultilaterationFix solveFrom(const std::vector<RangeMeasurement>& ranges, const std::map<int, Vec3>& bs,
                             const Vec3& initial_guess, const MultilaterationParams& p);

// Closed-form start: differencing the squared range equations against the first one gives the linear system
// 2 (b_k - b_1)^T p = |b_k|^2 - |b_1|^2 - r_k^2 + r_1^2 (exact for noise-free ranges; needs >= 4 stations).
bool linearStart(const std::vector<RangeMeasurement>& ranges, const std::map<int, Vec3>& bs, Vec3* p) {
  std::vector<std::pair<Vec3, double>> u;
  for (const auto& r : ranges) {
    auto it = bs.find(r.bs_id);
    if (it != bs.end() && std::isfinite(r.range_m)) u.push_back({it->second, r.range_m});
  }
  if (u.size() < 4) return false;
  Eigen::MatrixXd A(u.size() - 1, 3);
  Eigen::VectorXd b(u.size() - 1);
  for (size_t k = 1; k < u.size(); ++k) {
    A.row(k - 1) = 2.0 * (u[k].first - u[0].first).transpose();
    b(k - 1) = u[k].first.squaredNorm() - u[0].first.squaredNorm() - u[k].second * u[k].second +
               u[0].second * u[0].second;
  }
  *p = A.colPivHouseholderQr().solve(b);
  return p->allFinite();
}
}  // namespace

MultilaterationFix multilaterate(const std::vector<RangeMeasurement>& ranges, const std::map<int, Vec3>& bs,
                                 const Vec3& initial_guess, const MultilaterationParams& p) {
  MultilaterationFix f = solveFrom(ranges, bs, initial_guess, p);
  // A guess near the stations' plane can send Gauss-Newton to the mirror solution or make it oscillate: retry
  // once from the closed-form linear solution.
  Vec3 lin;
  if (!f.ok && (f.reason == "not_converged" || f.reason == "residual_test") && linearStart(ranges, bs, &lin)) {
    MultilaterationFix g = solveFrom(ranges, bs, lin, p);
    if (g.ok) return g;
  }
  return f;
}

namespace {
MultilaterationFix solveFrom(const std::vector<RangeMeasurement>& ranges, const std::map<int, Vec3>& bs,
                             const Vec3& initial_guess, const MultilaterationParams& p) {
  MultilaterationFix f;
  std::vector<std::pair<Vec3, RangeMeasurement>> use;
  std::set<int> ids;
  for (const auto& r : ranges) {
    auto it = bs.find(r.bs_id);
    if (it == bs.end() || !std::isfinite(r.range_m) || !(r.sigma_m > 0.0)) continue;
    use.push_back({it->second, r});
    ids.insert(r.bs_id);
  }
  if (int(ids.size()) < p.min_stations || use.empty()) {
    f.reason = "too_few_stations";
    return f;
  }
  Vec3 x = initial_guess;
  bool converged = false;
  Mat3 H = Mat3::Zero();
  for (int it = 0; it < p.max_iterations; ++it) {
    H.setZero();
    Vec3 g = Vec3::Zero();
    for (const auto& u : use) {
      const Vec3 d = x - u.first;
      const double n = std::max(d.norm(), 1e-9);
      const Vec3 J = d / n;  // d||x - b|| / dx
      const double w = 1.0 / (u.second.sigma_m * u.second.sigma_m);
      const double res = u.second.range_m - n;
      H += w * J * J.transpose();
      g += w * J * res;
    }
    Eigen::SelfAdjointEigenSolver<Mat3> es(H);
    const double lmin = es.eigenvalues()(0), lmax = es.eigenvalues()(2);
    f.condition = lmin > 0.0 ? lmax / lmin : std::numeric_limits<double>::infinity();
    if (!(f.condition <= p.max_condition)) {
      f.reason = "ill_conditioned";
      f.iterations = it + 1;
      return f;
    }
    Vec3 dx = H.ldlt().solve(g);
    if (dx.norm() > p.max_step_m) dx *= p.max_step_m / dx.norm();
    x += dx;
    f.iterations = it + 1;
    if (dx.norm() < p.tol_m) {
      converged = true;
      break;
    }
  }
  // Final Jacobian, conditioning and residual at the solution.
  H.setZero();
  f.chi2 = 0.0;
  for (const auto& u : use) {
    const Vec3 d = x - u.first;
    const double n = std::max(d.norm(), 1e-9);
    const Vec3 J = d / n;
    const double w = 1.0 / (u.second.sigma_m * u.second.sigma_m);
    H += w * J * J.transpose();
    f.chi2 += w * (u.second.range_m - n) * (u.second.range_m - n);
  }
  Eigen::SelfAdjointEigenSolver<Mat3> es(H);
  f.condition = es.eigenvalues()(0) > 0.0 ? es.eigenvalues()(2) / es.eigenvalues()(0)
                                          : std::numeric_limits<double>::infinity();
  f.p = x;
  if (!converged) {
    f.reason = "not_converged";
    return f;
  }
  if (!(f.condition <= p.max_condition)) {
    f.reason = "ill_conditioned";
    return f;
  }
  const int dof = int(use.size()) - 3;
  if (p.max_chi2_per_dof > 0.0 && dof > 0 && f.chi2 / dof > p.max_chi2_per_dof) {
    f.reason = "residual_test";
    return f;
  }
  f.covariance = H.inverse();
  f.ok = true;
  return f;
}
}  // namespace

MultilaterationEstimator::MultilaterationEstimator(const MultilaterationParams& p) : EpochFilterBase(p.input), p_(p) {
  throwIfInvalid("multilateration parameters", p.validate());
}

void MultilaterationEstimator::start(const NavState& x0) { guess_ = x0.pose.p_body_in_world; }

std::optional<NavState> MultilaterationEstimator::advance(double t, const std::vector<ImuPiece>&,
                                                                 const std::vector<RangeMeasurement>& ranges,
                                                                 std::string* status) {
  if (ranges.empty()) return std::nullopt;  // no TOA epoch here (the grid runs at twice the TOA rate)
  ++epochs_;
  const auto f = multilaterate(ranges, stations(), guess_, p_);
  if (!f.ok) {
    reject("multilateration_" + f.reason, "no fix at t=" + std::to_string(t) + " (" + std::to_string(ranges.size()) +
                                              " ranges, condition " + std::to_string(f.condition) + ")");
    *status = f.reason;
    return std::nullopt;
  }
  ++fixes_;
  guess_ = f.p;
  NavState s;
  s.t_s = t;
  s.pose.p_body_in_world = f.p;  // attitude: none (identity placeholder; hasOrientation() is false)
  return s;
}

std::map<std::string, double> MultilaterationEstimator::diagnostics() const {
  return {{"epochs", double(epochs_)}, {"fixes", double(fixes_)}, {"failed_fixes", double(epochs_ - fixes_)},
          {"ranges_at_start_unused", double(ranges_at_start_)}};
}

std::vector<std::string> MultilaterationParams::validate() const {
  std::vector<std::string> p = input.validate();
  if (min_stations < 3) p.push_back("min_stations: must be >= 3 (a 3D fix)");
  if (max_iterations < 1) p.push_back("max_iterations: must be >= 1");
  for (double v : {tol_m, max_condition, max_step_m})
    if (!(v > 0) || !std::isfinite(v)) {
      p.push_back("tol_m, max_condition, max_step_m must be positive and finite");
      break;
    }
  if (!(max_chi2_per_dof >= 0)) p.push_back("max_chi2_per_dof: must be >= 0");
  return p;
}

ParamTable MultilaterationParams::table() {
  ParamTable t = input.table();
  t.add("min_stations", &min_stations).add("max_iterations", &max_iterations).add("tol_m", &tol_m);
  t.add("max_condition", &max_condition).add("max_chi2_per_dof", &max_chi2_per_dof).add("max_step_m", &max_step_m);
  return t;
}

}  // namespace baseline
}  // namespace til
