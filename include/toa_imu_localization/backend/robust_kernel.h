/// @file robust_kernel.h
/// @brief Robust kernels applied to a factor's whitened residual norm e = ||W r||.
///
/// Iteratively reweighted least squares: the linearised factor is scaled by sqrt(w(e)), with the weights of
/// Zhang, "Parameter estimation techniques: a tutorial with application to conic fitting" (1997), Table 1:
///   Huber:  rho(e) = e^2/2 (e <= k),  k (e - k/2) (e > k);     w(e) = 1 (e <= k),  k / e (e > k)
///   Cauchy: rho(e) = k^2/2 log(1 + e^2/k^2);                    w(e) = 1 / (1 + e^2/k^2)
#pragma once

#include <cmath>
#include <stdexcept>
#include <string>

namespace til {
namespace backend {

struct RobustKernel {
  enum class Type { kNone, kHuber, kCauchy };
  Type type = Type::kNone;
  double k = 1.345;  ///< threshold in whitened units (sigmas); 1.345 gives Huber 95 % Gaussian efficiency

  static RobustKernel none() { return {}; }
  static RobustKernel huber(double k) { return {Type::kHuber, k}; }
  static RobustKernel cauchy(double k) { return {Type::kCauchy, k}; }
  /// Parse "none", "huber" or "cauchy" (throws std::invalid_argument otherwise).
  static RobustKernel fromString(const std::string& name, double k);

  /// Cost rho(e) for whitened residual norm e (equals e^2/2 without a kernel).
  double cost(double e) const {
    switch (type) {
      case Type::kHuber: return e <= k ? 0.5 * e * e : k * (e - 0.5 * k);
      case Type::kCauchy: return 0.5 * k * k * std::log1p(e * e / (k * k));
      default: return 0.5 * e * e;
    }
  }
  /// IRLS weight w(e).
  double weight(double e) const {
    switch (type) {
      case Type::kHuber: return e <= k ? 1.0 : k / e;
      case Type::kCauchy: return 1.0 / (1.0 + e * e / (k * k));
      default: return 1.0;
    }
  }
};

inline RobustKernel RobustKernel::fromString(const std::string& name, double k) {
  if (name == "none") return none();
  if (name == "huber") return huber(k);
  if (name == "cauchy") return cauchy(k);
  throw std::invalid_argument("robust kernel '" + name + "' is not one of none, huber, cauchy");
}

}  // namespace backend
}  // namespace til
