#include "toa_imu_localization/backend/factor.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <stdexcept>

namespace til {
namespace backend {

VecX Factor::whitenedNlosMean() const {
  VecX m = VecX::Zero(residualDim());
  const double sign = lateMeasurementSign();
  if (residualDim() == 1 && sign != 0.0) m[0] = sqrt_info_(0, 0) * sign * kernel_.nlos_mean;
  return m;
}

double Factor::linearize(const Values& x, VecX& b, std::vector<MatX>& A) const {
  const VecX r = evaluate(x, &A);
  b.noalias() = sqrt_info_ * r;
  for (auto& Ai : A) Ai = sqrt_info_ * Ai;
  if (kernel_.type == RobustKernel::Type::kMaxMixture) {
    // The chosen component's Gaussian (Olson and Agarwal 2013, Sec. 3): see robust_kernel.h.
    const VecX m = whitenedNlosMean();
    double cost = 0.0;
    if (kernel_.mixtureChoosesNlos(b, m, &cost)) {
      const double inv_s = 1.0 / kernel_.nlos_scale;
      b = (b - m) * inv_s;
      for (auto& Ai : A) Ai *= inv_s;
    }
    return cost;
  }
  const double e = b.norm();
  if (kernel_.type != RobustKernel::Type::kNone) {
    const double s = std::sqrt(kernel_.weight(e));
    b *= s;
    for (auto& Ai : A) Ai *= s;
  }
  return kernel_.cost(e);
}

double Factor::error(const Values& x) const {
  const VecX r = evaluate(x, nullptr);
  const VecX b = sqrt_info_ * r;
  if (kernel_.type == RobustKernel::Type::kMaxMixture) {
    double cost = 0.0;
    kernel_.mixtureChoosesNlos(b, whitenedNlosMean(), &cost);
    return cost;
  }
  return kernel_.cost(b.norm());
}

bool Factor::downweighted(const Values& x) const {
  if (kernel_.type == RobustKernel::Type::kNone) return false;
  const VecX b = sqrt_info_ * evaluate(x, nullptr);
  if (kernel_.type == RobustKernel::Type::kMaxMixture) return kernel_.mixtureChoosesNlos(b, whitenedNlosMean(), nullptr);
  return b.norm() > kernel_.k;
}

MatX sqrtInformationFromCovariance(const MatX& Sigma) {
  Eigen::LLT<MatX> llt(Sigma);
  if (llt.info() != Eigen::Success) throw std::invalid_argument("covariance is not positive definite");
  const int n = int(Sigma.rows());
  MatX W = MatX::Identity(n, n);
  llt.matrixL().solveInPlace(W);  // W = L^-1: (L^-1)^T L^-1 = (L L^T)^-1
  return W;
}

MatX repairedCovariance(const MatX& Sigma, double min_variance, double relative_floor, bool* repaired) {
  if (Sigma.rows() != Sigma.cols()) throw std::invalid_argument("covariance is not square");
  if (!Sigma.allFinite()) throw std::invalid_argument("covariance is not finite");
  const MatX S = 0.5 * (Sigma + Sigma.transpose());
  if (repaired) *repaired = false;
  Eigen::LLT<MatX> llt(S);
  if (llt.info() == Eigen::Success) return S;
  Eigen::SelfAdjointEigenSolver<MatX> es(S);
  const double floor = std::max(min_variance, relative_floor * std::max(0.0, es.eigenvalues().maxCoeff()));
  const VecX lam = es.eigenvalues().cwiseMax(floor);
  if (repaired) *repaired = true;
  return es.eigenvectors() * lam.asDiagonal() * es.eigenvectors().transpose();
}

MatX sqrtInformationFromSigmas(const VecX& sigmas) {
  for (int i = 0; i < sigmas.size(); ++i)
    if (!(sigmas[i] > 0.0)) throw std::invalid_argument("noise sigma must be positive");
  return sigmas.cwiseInverse().asDiagonal();
}

}  // namespace backend
}  // namespace til
