#include "toa_imu_localization/backend/factor.h"

#include <Eigen/Cholesky>
#include <stdexcept>

namespace til {
namespace backend {

double Factor::linearize(const Values& x, VecX& b, std::vector<MatX>& A) const {
  const VecX r = evaluate(x, &A);
  b.noalias() = sqrt_info_ * r;
  for (auto& Ai : A) Ai = sqrt_info_ * Ai;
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
  return kernel_.cost((sqrt_info_ * r).norm());
}

MatX sqrtInformationFromCovariance(const MatX& Sigma) {
  Eigen::LLT<MatX> llt(Sigma);
  if (llt.info() != Eigen::Success) throw std::invalid_argument("covariance is not positive definite");
  const int n = int(Sigma.rows());
  MatX W = MatX::Identity(n, n);
  llt.matrixL().solveInPlace(W);  // W = L^-1: (L^-1)^T L^-1 = (L L^T)^-1
  return W;
}

MatX sqrtInformationFromSigmas(const VecX& sigmas) {
  for (int i = 0; i < sigmas.size(); ++i)
    if (!(sigmas[i] > 0.0)) throw std::invalid_argument("noise sigma must be positive");
  return sigmas.cwiseInverse().asDiagonal();
}

}  // namespace backend
}  // namespace til
