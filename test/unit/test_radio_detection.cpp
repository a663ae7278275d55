// Receiver: correlation, first-peak detection (paper mode), sub-sample refinement, multipath bias direction, noise
// power versus the configured SNR, and the refined estimator against the Cramer-Rao bound.
#include <gtest/gtest.h>

#include <cmath>

#include "toa_imu_localization/radio/correlator.h"
#include "toa_imu_localization/radio/rng.h"
#include "toa_imu_localization/radio/toa_generator.h"

using namespace til::radio;

namespace {

// Received PRS for given paths (delay [samples], complex gain), noise-free, on every carried subcarrier.
std::vector<cd> receive(const PrsConfig& cfg, const PrsGrid& g, const std::vector<std::pair<double, cd>>& paths) {
  std::vector<cd> y(cfg.numSubcarriers(), cd(0, 0));
  for (int k = 0; k < cfg.numSubcarriers(); ++k) {
    const double f_norm = static_cast<double>(k - cfg.numSubcarriers() / 2) / cfg.fft_size;
    for (const auto& p : paths) y[k] += g.value[k] * p.second * std::polar(1.0, -2.0 * M_PI * f_norm * p.first);
  }
  return y;
}

struct Fixture {
  PrsConfig prs;
  DetectorConfig det;
  PrsGrid grid;
  Fixture() : grid(buildPrsGrid(prs, 5, 1)) {}
};

}  // namespace

TEST(RadioDetection, NoiseFreeSinglePathRefinedBelowOneCentimetre) {
  Fixture f;
  Correlator c(f.prs, f.det);
  const double dx = f.prs.sampleSpacingM();
  for (double delay = 20.0; delay < 90.0; delay += 3.37) {  // fractional parts spread over [0, 1)
    c.correlate(receive(f.prs, f.grid, {{delay, std::polar(1.0, 0.7 * delay)}}), f.grid.value);
    const Detection r = c.detect(DetectionMode::kRefined);
    ASSERT_TRUE(r.detected);
    EXPECT_LT(std::abs(r.range_m - delay * dx), 0.01) << "delay " << delay;  // spec: < 1 cm noise-free
    c.correlate(receive(f.prs, f.grid, {{delay, std::polar(1.0, 0.7 * delay)}}), f.grid.value);
    const Detection p = c.detect(DetectionMode::kPaper);
    ASSERT_TRUE(p.detected);
    EXPECT_EQ(p.peak_index, static_cast<int>(std::lround(delay))) << "paper mode rounds to the nearest sample";
    EXPECT_DOUBLE_EQ(p.range_m, std::lround(delay) * dx);
  }
}

TEST(RadioDetection, ProfileNormalisation) {
  Fixture f;
  Correlator c(f.prs, f.det);
  c.correlate(receive(f.prs, f.grid, {{40.0, cd(1, 0)}}), f.grid.value);
  EXPECT_NEAR(std::abs(c.profile()[40]), 1.0, 1e-12);  // unit path at an integer delay -> |R| = 1 by construction
}

TEST(RadioDetection, DelayedClusterBiasesLateNeverEarly) {
  // A cluster behind the LOS tap that adds constructively (phase within +-60 deg of the LOS) moves the merged
  // first peak later, in both modes. (Destructive interference can move it earlier; that is why the phase is
  // restricted here: the test checks the direction of the constructive-merging bias the paper-mode mean has.)
  Fixture f;
  Correlator c(f.prs, f.det);
  RandomStream rs(42);
  int late = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const double los = 30.0 + 10.0 * rs.uniform();
    const double excess = 0.1 + 1.4 * rs.uniform();  // within about 1/B of the LOS tap
    const double amp = 0.2 + 0.7 * rs.uniform();
    const double phase = (rs.uniform() - 0.5) * 2.0 * M_PI / 3.0;
    const auto y1 = receive(f.prs, f.grid, {{los, cd(1, 0)}});
    const auto y2 = receive(f.prs, f.grid, {{los, cd(1, 0)}, {los + excess, std::polar(amp, phase)}});
    c.correlate(y1, f.grid.value);
    const Detection p1 = c.detect(DetectionMode::kPaper);
    c.correlate(y1, f.grid.value);
    const Detection r1 = c.detect(DetectionMode::kRefined);
    c.correlate(y2, f.grid.value);
    const Detection p2 = c.detect(DetectionMode::kPaper);
    c.correlate(y2, f.grid.value);
    const Detection r2 = c.detect(DetectionMode::kRefined);
    ASSERT_TRUE(p1.detected && p2.detected && r1.detected && r2.detected);
    EXPECT_GE(p2.peak_index, p1.peak_index) << "paper mode moved early, trial " << trial;
    EXPECT_GE(r2.delay_samples, r1.delay_samples - 1e-6) << "refined moved early, trial " << trial;  // 1e-6: Newton tolerance
    late += r2.delay_samples > r1.delay_samples + 1e-3;
  }
  EXPECT_GT(late, 150);  // and it really is late in most cases, not merely "not early"
}

TEST(RadioDetection, MeasuredNoisePowerMatchesConfiguredSnr) {
  Fixture f;
  for (double snr_db : {0.0, 10.0, 20.0}) {
    std::vector<cd> H(f.prs.numSubcarriers(), cd(1, 0));  // unit channel: signal power 1 per RE
    RandomStream noise(7);
    std::vector<cd> y;
    receivePrs(H, f.grid, snr_db, noise, y);
    double pn = 0.0;
    for (int k = 0; k < f.prs.numSubcarriers(); ++k) pn += std::norm(y[k] - H[k] * f.grid.value[k]);
    pn /= f.prs.numSubcarriers();
    // 3300 exponential samples: relative std 1.7 % = 0.075 dB; 0.3 dB is 4 sigma.
    EXPECT_NEAR(10.0 * std::log10(1.0 / pn), snr_db, 0.3);
    // The receiver's own noise-floor estimate (profile samples N/2..7N/8) agrees: E|R_noise|^2 = sigma^2 / num_sc.
    Correlator c(f.prs, f.det);
    c.correlate(y, f.grid.value);
    const Detection d = c.detect(DetectionMode::kPaper);
    // 1536 samples: 2.6 % = 0.11 dB std; 0.5 dB is 4.5 sigma.
    EXPECT_NEAR(10.0 * std::log10(1.0 / (d.noise_power * f.prs.numSubcarriers())), snr_db, 0.5);
  }
}

TEST(RadioDetection, RefinedStdWithinTwiceTheCrlbInPureLos) {
  Fixture f;
  Correlator c(f.prs, f.det);
  RandomStream rs(3), noise(11);
  const double snr_db = 10.0, dx = f.prs.sampleSpacingM();
  double s2 = 0.0;
  const int n = 300;
  std::vector<cd> y;
  for (int i = 0; i < n; ++i) {
    const double delay = 25.0 + 50.0 * rs.uniform();
    const auto clean = receive(f.prs, f.grid, {{delay, std::polar(1.0, 2 * M_PI * rs.uniform())}});
    std::vector<cd> H(clean.size());
    for (size_t k = 0; k < clean.size(); ++k) H[k] = clean[k] * std::conj(f.grid.value[k]);
    receivePrs(H, f.grid, snr_db, noise, y);
    c.correlate(y, f.grid.value);
    const Detection d = c.detect(DetectionMode::kRefined);
    ASSERT_TRUE(d.detected);
    const double e = d.range_m - delay * dx;
    s2 += e * e;
  }
  const double rmse = std::sqrt(s2 / n), crlb = crlbRangeStdM(f.prs, snr_db);
  // CRLB at 400 MHz, 10 dB/RE, 3300 REs: ~1.6 mm. An efficient estimator gives rmse ~ crlb (sample std of 300
  // draws: +-4 %); the spec's target is within 2x.
  EXPECT_NEAR(crlb, 0.00162, 0.0001);
  EXPECT_LT(rmse, 2.0 * crlb);
  EXPECT_GT(rmse, 0.7 * crlb);  // below the bound would mean the test (not the estimator) is wrong
}

TEST(RadioDetection, CrlbScalesWithSnrAndBandwidth) {
  PrsConfig a, b;
  b.scs_khz = 30;  // quarter bandwidth -> 4x the std
  EXPECT_NEAR(crlbRangeStdM(b, 10) / crlbRangeStdM(a, 10), 4.0, 1e-9);
  EXPECT_NEAR(crlbRangeStdM(a, 0) / crlbRangeStdM(a, 20), 10.0, 1e-9);
}

TEST(RadioDetection, SigmaOfPaperModeIncludesRounding) {
  Fixture f;
  Correlator c(f.prs, f.det);
  c.correlate(receive(f.prs, f.grid, {{33.3, cd(1, 0)}}), f.grid.value);
  const Detection p = c.detect(DetectionMode::kPaper);
  EXPECT_NEAR(p.sigma_m, f.prs.sampleSpacingM() / std::sqrt(12.0), 1e-3);  // noise-free: rounding term only
}
