#include "toa_imu_localization/backend/range_error_factors.h"

#include <cmath>
#include <stdexcept>

namespace til {
namespace backend {

GaussMarkovFactor::GaussMarkovFactor(Key a, Key b, double phi, double mean, double sigma_w)
    : Factor({a, b}, sqrtInformationFromSigmas(VecX::Constant(1, sigma_w))), phi_(phi), mean_(mean) {
  if (!std::isfinite(phi) || !std::isfinite(mean)) throw std::invalid_argument("GaussMarkovFactor: phi and mean must be finite");
}

GaussMarkovFactor GaussMarkovFactor::randomWalk(Key a, Key b, double walk, double dt_s) {
  if (!(dt_s > 0.0) || !(walk > 0.0)) throw std::invalid_argument("GaussMarkovFactor: walk and interval must be positive");
  return GaussMarkovFactor(a, b, 1.0, 0.0, walk * std::sqrt(dt_s));
}

GaussMarkovFactor GaussMarkovFactor::firstOrder(Key a, Key b, double sigma, double tau_s, double mean, double dt_s) {
  if (!(dt_s > 0.0) || !(tau_s > 0.0) || !(sigma > 0.0))
    throw std::invalid_argument("GaussMarkovFactor: sigma, tau and interval must be positive");
  const double phi = std::exp(-dt_s / tau_s);
  // 1 - phi^2 = -expm1(-2 T / tau), without cancellation for T << tau.
  return GaussMarkovFactor(a, b, phi, mean, sigma * std::sqrt(-std::expm1(-2.0 * dt_s / tau_s)));
}

VecX GaussMarkovFactor::evaluate(const Values& x, std::vector<MatX>* J) const {
  VecX r(1);
  r[0] = (x.scalar(keys_[1]) - mean_) - phi_ * (x.scalar(keys_[0]) - mean_);
  if (J) {
    J->resize(2);
    (*J)[0] = MatX::Constant(1, 1, -phi_);
    (*J)[1] = MatX::Constant(1, 1, 1.0);
  }
  return r;
}

MeanFactor::MeanFactor(std::vector<Key> keys, double sigma, double mean)
    : Factor(std::move(keys), sqrtInformationFromSigmas(VecX::Constant(1, sigma))), mean_(mean) {
  if (keys_.empty()) throw std::invalid_argument("MeanFactor: no variables");
}

VecX MeanFactor::evaluate(const Values& x, std::vector<MatX>* J) const {
  const double w = 1.0 / double(keys_.size());
  VecX r = VecX::Constant(1, -mean_);
  for (Key k : keys_) r[0] += w * x.scalar(k);
  if (J) J->assign(keys_.size(), MatX::Constant(1, 1, w));
  return r;
}

Eigen::Matrix2d ClockFactor::processNoise(double sf, double sg, double T) {
  Eigen::Matrix2d Q;
  Q << sf * T + sg * T * T * T / 3.0, sg * T * T / 2.0, sg * T * T / 2.0, sg * T;
  return Q;
}

ClockFactor::ClockFactor(Key a, Key b, double sf, double sg, double dt_s)
    : Factor({a, b}, MatX()), dt_(dt_s) {
  if (!(dt_s > 0.0) || !(sf > 0.0) || !(sg > 0.0))
    throw std::invalid_argument("ClockFactor: spectral densities and interval must be positive");
  sqrt_info_ = sqrtInformationFromCovariance(processNoise(sf, sg, dt_s));
}

VecX ClockFactor::evaluate(const Values& x, std::vector<MatX>* J) const {
  const Variable& a = x.at(keys_[0]);
  const Variable& b = x.at(keys_[1]);
  VecX r(2);
  r[0] = b.x[0] - (a.x[0] + dt_ * a.x[1]);
  r[1] = b.x[1] - a.x[1];
  if (J) {
    J->resize(2);
    MatX Phi(2, 2);
    Phi << 1.0, dt_, 0.0, 1.0;
    (*J)[0] = -Phi;
    (*J)[1] = MatX::Identity(2, 2);
  }
  return r;
}

}  // namespace backend
}  // namespace til
