/// @file range_error_factors.h
/// @brief Process models of the range-error states between two nodes: a scalar range bias (random walk or
///        first-order Gauss-Markov) and the two-state receiver clock (offset and drift).
///
/// Range bias, discretised over an interval T (Brown & Hwang, "Introduction to Random Signals and Applied Kalman
/// Filtering", 4th ed., Sec. 2.9 and Example 4.3: first-order Gauss-Markov x' = -x / tau + w):
///   beta_k - mu = phi (beta_{k-1} - mu) + w_k,   phi = exp(-T / tau),   Var(w_k) = sigma^2 (1 - phi^2),
/// with sigma the process's steady-state std and mu its mean; the random walk is phi = 1, Var(w_k) = q T (q the
/// walk's power spectral density [m^2/s]). Residual r = (beta_k - mu) - phi (beta_{k-1} - mu).
///
/// Receiver clock x = [c dt, c ddt/dt] (offset [m], drift [m/s]), the two-state model of Brown & Hwang Sec. 9.3
/// (also Groves, 2nd ed., Sec. 9.4.2.4): x_k = Phi x_{k-1} + w_k, Phi = [1 T; 0 1],
///   Q = [ S_f T + S_g T^3 / 3,  S_g T^2 / 2 ;  S_g T^2 / 2,  S_g T ],
/// S_f [m^2/s] the white frequency (offset) noise and S_g [m^2/s^3] the random-walk frequency (drift) noise
/// spectral densities, both already multiplied by c^2. Residual r = x_k - Phi x_{k-1}.
#pragma once

#include "toa_imu_localization/backend/factor.h"

namespace til {
namespace backend {

class GaussMarkovFactor : public Factor {
 public:
  /// Between Scalar variables a (node k-1) and b (node k): r = (b - mean) - phi (a - mean), Sigma = sigma_w^2.
  GaussMarkovFactor(Key a, Key b, double phi, double mean, double sigma_w);
  /// Random walk over dt_s with walk [m/sqrt(s)]: phi = 1, sigma_w = walk sqrt(dt).
  static GaussMarkovFactor randomWalk(Key a, Key b, double walk, double dt_s);
  /// First-order Gauss-Markov over dt_s with time constant tau_s and steady-state sigma around mean.
  static GaussMarkovFactor firstOrder(Key a, Key b, double sigma, double tau_s, double mean, double dt_s);
  VecX evaluate(const Values& x, std::vector<MatX>* J) const override;
  double phi() const { return phi_; }

 private:
  double phi_, mean_;
};

/// The mean of several Scalar variables about a value: r = (1/N) sum_i x_i - mean, Sigma = sigma^2. Ties the common mode of the range
/// biases of one node. That is one of the directions ranges cannot see: biases beta_i = -u_i . dp (u_i the line-of-sight
/// unit vectors) hide any position offset dp (docs/measurement_models.md, "What bias states cost").
class MeanFactor : public Factor {
 public:
  MeanFactor(std::vector<Key> keys, double sigma, double mean = 0.0);
  VecX evaluate(const Values& x, std::vector<MatX>* J) const override;

 private:
  double mean_;
};

class ClockFactor : public Factor {
 public:
  /// Between Clock variables a (node k-1) and b (node k) over dt_s > 0.
  ClockFactor(Key a, Key b, double offset_psd, double drift_psd, double dt_s);
  /// The discretised process noise Q above.
  static Eigen::Matrix2d processNoise(double offset_psd, double drift_psd, double dt_s);
  VecX evaluate(const Values& x, std::vector<MatX>* J) const override;

 private:
  double dt_;
};

}  // namespace backend
}  // namespace til
