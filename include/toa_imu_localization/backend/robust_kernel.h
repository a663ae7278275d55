/// @file robust_kernel.h
/// @brief Robust kernels applied to a factor's whitened residual norm e = ||W r||.
///
/// Iteratively reweighted least squares: the linearised factor is scaled by sqrt(w(e)), with the weights of
/// Zhang, "Parameter estimation techniques: a tutorial with application to conic fitting" (1997), Table 1:
///   Huber:  rho(e) = e^2/2 (e <= k),  k (e - k/2) (e > k);     w(e) = 1 (e <= k),  k / e (e > k)
///   Cauchy: rho(e) = k^2/2 log(1 + e^2/k^2);                    w(e) = 1 / (1 + e^2/k^2)
///
/// Max-mixture (Olson and Agarwal, "Inference on networks of mixtures for robust robot mapping", IJRR 32(7), 2013,
/// Sec. 3): the error is modelled as p(r) = max_j w_j N(r; mu_j, Sigma_j) with a LOS component N(0, Sigma)
/// (weight 1 - w) and a broad NLOS component N(mu, s^2 Sigma) (weight w). In whitened units (b = W r, m = W mu,
/// d = dim b) -log p is, up to a constant common to both components,
///   LOS:  1/2 |b|^2
///   NLOS: 1/2 |(b - m) / s|^2 + c,   c = d log s - log(w / (1 - w))
/// and the component with the smaller value (the larger likelihood) is chosen at each evaluation; the factor then
/// is that component's Gaussian (whitened residual (b - m)/s, Jacobian W J / s), not an IRLS reweighting. The
/// constant c does not depend on x, so it is dropped from the linear system as in the paper, but it is kept in the
/// cost, which makes the cost min(LOS, NLOS) continuous where the component switches (Sec. 3.1). The NLOS mean is
/// applied along the factor's late-measurement direction (Factor::lateMeasurementSign); factors with no such
/// direction (TDOA, vector residuals) use a zero-mean NLOS component.
#pragma once

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace til {
namespace backend {

struct RobustKernel {
  enum class Type { kNone, kHuber, kCauchy, kMaxMixture };
  Type type = Type::kNone;
  double k = 1.345;  ///< threshold in whitened units (sigmas); 1.345 gives Huber 95 % Gaussian efficiency
  // Max-mixture only (see the file comment).
  double nlos_weight = 0.05;   ///< w in (0, 1): prior weight of the NLOS component
  double nlos_scale = 1000.0;  ///< s > 1: NLOS std as a multiple of the LOS std
  double nlos_mean = 0.0;    ///< mu >= 0: NLOS mean in the residual's own units (metres for ranges), late side

  static RobustKernel none() { return {}; }
  static RobustKernel huber(double k) { return {Type::kHuber, k}; }
  static RobustKernel cauchy(double k) { return {Type::kCauchy, k}; }
  /// Throws std::invalid_argument naming the value if w is not in (0, 1), s not > 1 or mu not >= 0 (or not finite).
  static RobustKernel maxMixture(double nlos_weight, double nlos_scale, double nlos_mean);
  /// Parse "none", "huber", "cauchy" or "max_mixture" (throws std::invalid_argument otherwise). k is the
  /// threshold of huber / cauchy; max_mixture takes the mixture parameters (checked as in maxMixture()).
  static RobustKernel fromString(const std::string& name, double k, double nlos_weight = 0.05,
                                 double nlos_scale = 1000.0, double nlos_mean = 0.0);

  /// Max-mixture: the NLOS component's constant c = d log s - log(w / (1 - w)) for residual dimension d.
  double mixtureNlosConstant(int dim) const { return dim * std::log(nlos_scale) - std::log(nlos_weight / (1.0 - nlos_weight)); }
  /// Max-mixture choice for the whitened residual b and the whitened NLOS mean m (same size as b):
  /// true if the NLOS component has the larger likelihood (ties go to LOS); *cost receives min(LOS, NLOS).
  template <class V>
  bool mixtureChoosesNlos(const V& b, const V& m, double* cost) const {
    const double los = 0.5 * b.squaredNorm();
    const double nlos = 0.5 * (b - m).squaredNorm() / (nlos_scale * nlos_scale) + mixtureNlosConstant(int(b.size()));
    if (cost) *cost = std::min(los, nlos);
    return nlos < los;
  }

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

inline RobustKernel RobustKernel::maxMixture(double w, double s, double mu) {
  if (!(w > 0.0 && w < 1.0)) throw std::invalid_argument("max-mixture NLOS weight " + std::to_string(w) + " is not in (0, 1)");
  if (!(s > 1.0) || !std::isfinite(s))
    throw std::invalid_argument("max-mixture NLOS scale " + std::to_string(s) + " is not > 1 and finite");
  if (!(mu >= 0.0) || !std::isfinite(mu))
    throw std::invalid_argument("max-mixture NLOS mean " + std::to_string(mu) + " is not >= 0 and finite");
  RobustKernel r;
  r.type = Type::kMaxMixture;
  r.nlos_weight = w;
  r.nlos_scale = s;
  r.nlos_mean = mu;
  return r;
}

inline RobustKernel RobustKernel::fromString(const std::string& name, double k, double nlos_weight,
                                             double nlos_scale, double nlos_mean) {
  if (name == "none") return none();
  if (name == "huber") return huber(k);
  if (name == "cauchy") return cauchy(k);
  if (name == "max_mixture") return maxMixture(nlos_weight, nlos_scale, nlos_mean);
  throw std::invalid_argument("robust kernel '" + name + "' is not one of none, huber, cauchy, max_mixture");
}

}  // namespace backend
}  // namespace til
