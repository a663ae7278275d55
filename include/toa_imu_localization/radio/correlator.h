/// @file correlator.h
/// @brief Receiver: matched filter (FFT-based correlation with the BS's PRS replica), noise-floor estimate, the
/// first-peak detector (paper mode) and its sub-sample refinement (refined mode); plus the TOA Cramer-Rao bound.
#pragma once

#include <memory>
#include <vector>

#include "toa_imu_localization/radio/prs.h"
#include "toa_imu_localization/radio/toa_config.h"

namespace til::radio {

/// The result of one detection.
struct Detection {
  bool detected = false;
  int peak_index = -1;        ///< integer sample of the detected first peak
  double delay_samples = 0;   ///< estimated delay [samples] (integer in paper mode)
  double range_m = 0;         ///< c * delay
  double sigma_m = 0;         ///< per-measurement 1-sigma [m]
  double threshold = 0;       ///< detection threshold on |R|
  double peak_magnitude = 0;  ///< |R| at the detected peak
  double path_magnitude = 0;  ///< |R| at the estimated delay (refined: at the sub-sample delay; paper: the peak)
  double max_magnitude = 0;   ///< strongest |R| in the search window
  double noise_power = 0;     ///< estimated noise power per profile sample (E|R_noise|^2)
  bool first_is_strongest = false;  ///< the detected peak is the strongest one in the window
};

/// Matched filter and detector for one PRS configuration. Owns its FFTW plan (FFTW_ESTIMATE: the plan, hence
/// the floating-point result, does not depend on timing measurements, which keeps runs bit-identical).
/// Not thread-safe: use one Correlator per thread.
class Correlator {
 public:
  Correlator(const PrsConfig& prs, const DetectorConfig& det);
  ~Correlator();
  Correlator(const Correlator&) = delete;
  Correlator& operator=(const Correlator&) = delete;

  /// Correlation profile R[n], n = 0..N-1 (delay n samples, circular): R = IFFT(Y conj(X)) / num_sc, so a
  /// unit-gain path at an integer delay gives |R| = 1 there. y, x: received and replica values per subcarrier.
  const std::vector<cd>& correlate(const std::vector<cd>& y, const std::vector<cd>& x);
  /// Detect on the last profile; z = Y conj(X) per subcarrier is kept for the refinement.
  Detection detect(DetectionMode mode);
  const std::vector<cd>& profile() const { return r_; }
  /// Search window end (inclusive) in samples: the CP length.
  int searchEnd() const { return prs_.cpSamples(); }
  /// |R(tau)| of the band-limited correlation at a fractional delay tau [samples] (direct evaluation).
  double magnitudeAt(double tau_samples) const;

 private:
  PrsConfig prs_;
  DetectorConfig det_;
  int n_, num_sc_;
  std::vector<cd> z_;      // Y conj(X) per subcarrier
  std::vector<double> window_;  // spectral taper of the detection profile (1 for "none")
  double mean_w2_ = 1.0;        // mean of window^2: noise power gain of the taper
  std::vector<cd> bins_;   // FFT input
  std::vector<cd> r_;      // profile
  std::vector<double> f_norm_;  // (k - num_sc/2) / N: baseband frequency in cycles per sample
  void* plan_ = nullptr;
  double refine(int n0) const;
};

/// Cramer-Rao bound of the range std [m] for the PRS of `prs` (every carried subcarrier, |X| = 1) in complex white
/// noise at `snr_db` per resource element, single path of unit gain, unknown phase:
/// var(tau) >= 1 / (8 pi^2 beta^2 SNR_total), beta^2 = mean f_k^2 - (mean f_k)^2, SNR_total = num_sc * SNR.
double crlbRangeStdM(const PrsConfig& prs, double snr_db);
/// The same bound for a given total SNR (sum over REs of |H X|^2 / sigma^2).
double crlbRangeStdFromTotalSnr(const PrsConfig& prs, double snr_total);

}  // namespace til::radio
