// Matched filter, first-peak detector and sub-sample refinement; TOA Cramer-Rao bound (Kay, "Fundamentals of
// Statistical Signal Processing: Estimation Theory", 1993, §3.11 range estimation; RADIO_FACTS.md).
#include "toa_imu_localization/radio/correlator.h"

#include <fftw3.h>

#include <algorithm>
#include <cmath>

namespace til::radio {

Correlator::Correlator(const PrsConfig& prs, const DetectorConfig& det)
    : prs_(prs), det_(det), n_(prs.fft_size), num_sc_(prs.numSubcarriers()) {
  throwIfProblems("invalid PRS configuration", prs.validate());
  throwIfProblems("invalid detector configuration", det.validate());
  z_.assign(num_sc_, cd(0, 0));
  bins_.assign(n_, cd(0, 0));
  r_.assign(n_, cd(0, 0));
  f_norm_.resize(num_sc_);
  for (int k = 0; k < num_sc_; ++k) f_norm_[k] = static_cast<double>(k - num_sc_ / 2) / n_;
  // Generalised cosine tapers over the occupied band (Harris, Proc. IEEE 66(1), 1978), normalised to unit mean so
  // that a unit path still gives |R| ~ 1.
  window_.assign(num_sc_, 1.0);
  if (det_.spectral_window != "none") {
    const bool hamming = det_.spectral_window == "hamming";
    double sum = 0.0;
    for (int k = 0; k < num_sc_; ++k) {
      const double x = 2.0 * M_PI * (k + 0.5) / num_sc_;
      window_[k] = hamming ? 0.54 - 0.46 * std::cos(x) : 0.42 - 0.5 * std::cos(x) + 0.08 * std::cos(2.0 * x);
      sum += window_[k];
    }
    for (auto& w : window_) w *= num_sc_ / sum;
  }
  mean_w2_ = 0.0;
  for (double w : window_) mean_w2_ += w * w / num_sc_;
  plan_ = fftw_plan_dft_1d(n_, reinterpret_cast<fftw_complex*>(bins_.data()), reinterpret_cast<fftw_complex*>(r_.data()),
                           FFTW_BACKWARD, FFTW_ESTIMATE);
}

Correlator::~Correlator() {
  if (plan_) fftw_destroy_plan(static_cast<fftw_plan>(plan_));
}

const std::vector<cd>& Correlator::correlate(const std::vector<cd>& y, const std::vector<cd>& x) {
  std::fill(bins_.begin(), bins_.end(), cd(0, 0));
  const double s = 1.0 / num_sc_;
  for (int k = 0; k < num_sc_; ++k) {
    z_[k] = y[k] * std::conj(x[k]);
    const int b = ((k - num_sc_ / 2) % n_ + n_) % n_;
    bins_[b] = z_[k] * (s * window_[k]);
  }
  fftw_execute(static_cast<fftw_plan>(plan_));
  return r_;
}

double Correlator::magnitudeAt(double tau) const {
  const cd step = std::polar(1.0, 2.0 * M_PI * tau / n_);
  cd ph = std::polar(1.0, 2.0 * M_PI * f_norm_[0] * tau), acc(0, 0);
  for (int k = 0; k < num_sc_; ++k) {
    acc += z_[k] * ph;
    ph *= step;
  }
  return std::abs(acc) / num_sc_;
}

double Correlator::refine(int n0) const {
  // Start from parabolic interpolation of |R| at n0-1, n0, n0+1, then Newton steps on F(tau) = |R(tau)|^2 with
  // R(tau) = sum_k z_k exp(j 2 pi f_k tau), evaluated exactly (no interpolation bias): for a single path in white
  // noise the maximiser of |R|^2 is the maximum-likelihood delay estimate (attains the CRLB at high SNR).
  auto mag = [&](int i) { return std::abs(r_[(i % n_ + n_) % n_]); };
  const double am = mag(n0 - 1), a0 = mag(n0), ap = mag(n0 + 1);
  const double den = am - 2.0 * a0 + ap;
  double tau = n0 + (den < 0.0 ? std::clamp(0.5 * (am - ap) / den, -0.5, 0.5) : 0.0);
  const double tau_parabolic = tau;
  for (int it = 0; it < det_.refine_iterations; ++it) {
    const cd step = std::polar(1.0, 2.0 * M_PI * tau / n_);
    cd ph = std::polar(1.0, 2.0 * M_PI * f_norm_[0] * tau);
    cd r0(0, 0), r1(0, 0), r2(0, 0);
    for (int k = 0; k < num_sc_; ++k) {
      const cd t = z_[k] * ph;
      const double w = 2.0 * M_PI * f_norm_[k];
      r0 += t;
      r1 += cd(0.0, w) * t;
      r2 -= (w * w) * t;
      ph *= step;
    }
    const double d1 = 2.0 * std::real(std::conj(r0) * r1);
    const double d2 = 2.0 * (std::norm(r1) + std::real(std::conj(r0) * r2));
    if (!(d2 < 0.0)) return tau_parabolic;  // not at a maximum: keep the interpolated value
    const double dtau = -d1 / d2;
    tau = std::clamp(tau + dtau, n0 - 1.0, n0 + 1.0);
    if (std::abs(dtau) < 1e-7) break;
  }
  return tau;
}

Detection Correlator::detect(DetectionMode mode) {
  Detection d;
  const int end = searchEnd();
  // Noise floor from the half of the profile that no path of the window reaches (delays N/2 .. 7N/8).
  double np = 0.0;
  int cnt = 0;
  for (int i = n_ / 2; i < n_ - n_ / 8; ++i, ++cnt) np += std::norm(r_[i]);
  d.noise_power = np / cnt;
  double mx = 0.0;
  int imx = 0;
  for (int i = 0; i <= end; ++i) {
    const double m = std::abs(r_[i]);
    if (m > mx) mx = m, imx = i;
  }
  d.max_magnitude = mx;
  d.threshold = std::max(mx * std::pow(10.0, det_.threshold_rel_peak_db / 20.0),
                         std::sqrt(d.noise_power) * std::pow(10.0, det_.threshold_above_noise_db / 20.0));
  for (int i = 0; i <= end; ++i) {
    const double m = std::abs(r_[i]);
    if (m < d.threshold) continue;
    if (m >= std::abs(r_[(i - 1 + n_) % n_]) && m >= std::abs(r_[i + 1])) {
      d.detected = true;
      d.peak_index = i;
      d.peak_magnitude = m;
      break;
    }
  }
  if (!d.detected) {
    d.range_m = d.delay_samples = std::numeric_limits<double>::quiet_NaN();
    d.sigma_m = std::numeric_limits<double>::infinity();
    return d;
  }
  d.first_is_strongest = d.peak_index == imx;
  const double dx = prs_.sampleSpacingM();
  d.delay_samples = mode == DetectionMode::kRefined ? refine(d.peak_index) : d.peak_index;
  d.range_m = d.delay_samples * dx;
  const double a = mode == DetectionMode::kRefined ? magnitudeAt(d.delay_samples) : d.peak_magnitude;
  d.path_magnitude = a;
  // Total SNR of the untapered correlation: noise power of the tapered profile divided by the taper's gain.
  const double crlb = crlbRangeStdFromTotalSnr(prs_, a * a * mean_w2_ / std::max(d.noise_power, 1e-300));
  double var = crlb * crlb + det_.multipath_sigma_m * det_.multipath_sigma_m;
  if (mode == DetectionMode::kPaper) var += dx * dx / 12.0;
  d.sigma_m = std::sqrt(var);
  return d;
}

double crlbRangeStdFromTotalSnr(const PrsConfig& prs, double snr_total) {
  const int nsc = prs.numSubcarriers();
  const double scs = prs.scs_khz * 1e3;
  double m1 = 0.0, m2 = 0.0;
  for (int k = 0; k < nsc; ++k) {
    const double f = (k - nsc / 2) * scs;
    m1 += f;
    m2 += f * f;
  }
  m1 /= nsc;
  m2 /= nsc;
  const double beta2 = m2 - m1 * m1;
  return til::kSpeedOfLight / std::sqrt(8.0 * M_PI * M_PI * beta2 * snr_total);
}

double crlbRangeStdM(const PrsConfig& prs, double snr_db) {
  return crlbRangeStdFromTotalSnr(prs, prs.numSubcarriers() * std::pow(10.0, snr_db / 10.0));
}

}  // namespace til::radio
