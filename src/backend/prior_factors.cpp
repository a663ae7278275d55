#include "toa_imu_localization/backend/prior_factors.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <stdexcept>

#include "toa_imu_localization/common/so3.h"

namespace til {
namespace backend {

PriorFactor::PriorFactor(Key key, const Variable& prior, const VecX& sigmas)
    : Factor({key}, sqrtInformationFromSigmas(sigmas)), prior_(prior) {
  if (sigmas.size() != prior.dim()) throw std::invalid_argument("PriorFactor: one sigma per tangent component needed");
}

PriorFactor::PriorFactor(Key key, const Variable& prior, const MatX& cov, bool)
    : Factor({key}, sqrtInformationFromCovariance(cov)), prior_(prior) {
  if (cov.rows() != prior.dim()) throw std::invalid_argument("PriorFactor: covariance size differs from the tangent");
}

VecX PriorFactor::evaluate(const Values& x, std::vector<MatX>* J) const {
  const Variable& v = x.at(keys_[0]);
  const VecX r = prior_.localCoordinates(v);
  if (J) {
    J->resize(1);
    MatX& Jk = (*J)[0];
    Jk = MatX::Identity(v.dim(), v.dim());
    if (v.kind == VarKind::kPose) Jk.block<3, 3>(0, 0) = so3::rightJacobianInverse(r.head<3>());
  }
  return r;
}

MarginalFactor::MarginalFactor(std::vector<Key> keys, std::vector<Variable> x0, const MatX& H, const VecX& g,
                               double relative_floor)
    : Factor(std::move(keys), MatX()), x0_(std::move(x0)) {
  int n = 0;
  for (const auto& v : x0_) n += v.dim();
  if (x0_.size() != keys_.size() || H.rows() != n || H.cols() != n || g.size() != n)
    throw std::invalid_argument("MarginalFactor: keys, linearisation points and H, g do not match");
  const MatX Hs = 0.5 * (H + H.transpose());
  // Positive definite (the usual case): A = L^T from H = L L^T, b = -L^-1 g, a few microseconds. Otherwise the
  // eigen-decomposition below, which drops the directions H says nothing about.
  const Eigen::LLT<MatX> llt(Hs);
  if (n > 0 && llt.info() == Eigen::Success) {
    const MatX Lc = llt.matrixL();
    const double dmax = Lc.diagonal().maxCoeff(), dmin = Lc.diagonal().minCoeff();
    if (dmin * dmin > relative_floor * dmax * dmax) {
      A_ = Lc.transpose();
      b_ = -Lc.triangularView<Eigen::Lower>().solve(g);
      sqrt_info_ = MatX::Identity(n, n);
      return;
    }
  }
  const Eigen::SelfAdjointEigenSolver<MatX> es(Hs);
  if (es.info() != Eigen::Success) throw std::invalid_argument("MarginalFactor: H has no eigen-decomposition");
  const VecX& lam = es.eigenvalues();
  const double top = n > 0 ? lam.maxCoeff() : 0.0;
  std::vector<int> kept;
  for (int i = 0; i < n; ++i)
    if (top > 0.0 && lam[i] > relative_floor * top) kept.push_back(i);
  A_.resize(int(kept.size()), n);
  b_.resize(int(kept.size()));
  for (size_t r = 0; r < kept.size(); ++r) {
    const double sl = std::sqrt(lam[kept[r]]);
    A_.row(int(r)) = sl * es.eigenvectors().col(kept[r]).transpose();
    b_[int(r)] = -es.eigenvectors().col(kept[r]).dot(g) / sl;
  }
  sqrt_info_ = MatX::Identity(A_.rows(), A_.rows());
}

VecX MarginalFactor::evaluate(const Values& x, std::vector<MatX>* J) const {
  VecX s(A_.cols());
  int o = 0;
  for (size_t i = 0; i < keys_.size(); ++i) {
    const int d = x0_[i].dim();
    s.segment(o, d) = x0_[i].localCoordinates(x.at(keys_[i]));
    o += d;
  }
  if (J) {
    J->resize(keys_.size());
    o = 0;
    for (size_t i = 0; i < keys_.size(); ++i) {
      const int d = x0_[i].dim();
      (*J)[i] = A_.middleCols(o, d);
      o += d;
    }
  }
  return A_ * s + b_;
}

}  // namespace backend
}  // namespace til
