/// @file factor.h
/// @brief The factor contract shared by all factors and solvers.
///
/// A factor connects keys and defines a residual r(x) with a square-root information matrix W (W^T W = Sigma^-1).
/// evaluate() returns the unwhitened residual and, only when asked, its Jacobians with respect to each key's
/// tangent (see values.h). linearize() whitens both and applies the robust kernel (IRLS) so that the solvers see
/// the Gaussian factor || A dx + b ||^2 with A = sqrt(w) W J, b = sqrt(w) W r.
/// Model: GTSAM's NoiseModelFactor (borglab/gtsam, gtsam/nonlinear/NonlinearFactor.h), written anew.
#pragma once

#include <memory>
#include <vector>

#include "toa_imu_localization/backend/robust_kernel.h"
#include "toa_imu_localization/backend/values.h"

namespace til {
namespace backend {

class Factor {
 public:
  Factor(std::vector<Key> keys, MatX sqrt_information)
      : keys_(std::move(keys)), sqrt_info_(std::move(sqrt_information)) {}
  virtual ~Factor() = default;

  const std::vector<Key>& keys() const { return keys_; }
  int residualDim() const { return int(sqrt_info_.rows()); }
  /// Upper-triangular W with W^T W = Sigma^-1.
  const MatX& sqrtInformation() const { return sqrt_info_; }

  /// Unwhitened residual r(x) (size residualDim()). If J != nullptr, (*J)[i] = dr / d(tangent of keys()[i]),
  /// residualDim() x dim(keys()[i]); the vector is resized by the factor.
  virtual VecX evaluate(const Values& x, std::vector<MatX>* J) const = 0;

  /// Whitened, robustly reweighted residual and Jacobians; returns the factor's cost rho(||W r||).
  double linearize(const Values& x, VecX& b, std::vector<MatX>& A) const;
  /// Cost rho(||W r(x)||) (= 1/2 ||W r||^2 without a robust kernel).
  double error(const Values& x) const;

  /// Whether the robust kernel treats the factor as an outlier at x: Huber or Cauchy with ||W r(x)|| > k (Huber
  /// down-weights it; for Cauchy this is where its weight drops below 1/2), max-mixture choosing the NLOS
  /// component; never without a kernel.
  bool downweighted(const Values& x) const;

  /// For a 1-D residual: +1 or -1 if a late (long, NLOS) measurement makes the residual positive or negative, 0
  /// if there is no such direction (the max-mixture kernel then uses a zero-mean NLOS component).
  virtual double lateMeasurementSign() const { return 0.0; }

  void setRobustKernel(const RobustKernel& k) { kernel_ = k; }
  const RobustKernel& robustKernel() const { return kernel_; }

 protected:
  /// Max-mixture: W times the NLOS mean along lateMeasurementSign() (zero for vector residuals).
  VecX whitenedNlosMean() const;

  std::vector<Key> keys_;
  MatX sqrt_info_;
  RobustKernel kernel_;
};

using FactorPtr = std::shared_ptr<const Factor>;
using FactorList = std::vector<FactorPtr>;

/// W from a covariance: Sigma = L L^T (Cholesky) gives W = L^-1 (lower triangular; any W with W^T W = Sigma^-1
/// serves). Throws std::invalid_argument if Sigma is not positive definite.
MatX sqrtInformationFromCovariance(const MatX& Sigma);
/// A covariance made usable for a factor: symmetrised, and if it is not positive definite (a zero-length IMU
/// interval, rounding on a long gap), its eigenvalues are raised to at least
/// max(min_variance, relative_floor * largest eigenvalue). *repaired (optional) tells whether that was needed.
/// Throws std::invalid_argument only if Sigma is not square or not finite (nothing sensible can be made of it).
MatX repairedCovariance(const MatX& Sigma, double min_variance, double relative_floor, bool* repaired);
/// W = diag(1 / sigma_i).
MatX sqrtInformationFromSigmas(const VecX& sigmas);

}  // namespace backend
}  // namespace til
