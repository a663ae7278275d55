// Covariance consistency of the graph estimator (experiment/consistency.h) on short synthetic flights: the chi-square
// quantiles, the smoothed NEES and the ATE against the posterior Cramer-Rao bound over 5 seeds x 10 s.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <string>

#include "helpers/stations.h"
#include "toa_imu_localization/experiment/consistency.h"

using namespace til;
using namespace til::pipeline;

TEST(Consistency, ChiSquareQuantilesMatchTables) {
  // Reference values of the standard chi-square table (Abramowitz and Stegun, Table 26.8), to its printed digits.
  EXPECT_NEAR(chiSquareQuantile(0.975, 3), 9.34840, 1e-4);
  EXPECT_NEAR(chiSquareQuantile(0.025, 3), 0.215795, 1e-5);
  EXPECT_NEAR(chiSquareQuantile(0.975, 30), 46.9792, 1e-3);
  EXPECT_NEAR(chiSquareQuantile(0.025, 30), 16.7908, 1e-3);
  EXPECT_NEAR(chiSquareQuantile(0.5, 2), 2.0 * std::log(2.0), 1e-9);  // chi2(2) is exponential: median 2 ln 2
  EXPECT_NEAR(chiSquareQuantile(0.5, 300), 299.334, 1e-3);
  const Interval b = neesAverageInterval(100, 3, 0.95);  // chi2(300) 2.5 % and 97.5 %: 253.912, 349.874
  EXPECT_NEAR(b.lo, 2.53912, 1e-4);
  EXPECT_NEAR(b.hi, 3.49874, 1e-4);
  EXPECT_THROW(chiSquareQuantile(1.0, 3), std::invalid_argument);
}

TEST(Consistency, SmoothedCovarianceMatchesErrorsAndBound) {
  ConsistencyOptions opt;
  opt.stations = til::testing::paperStations(5);
  opt.duration_s = 10.0;
  const int seeds = 5;
  double nees_seed_mean = 0, online_seed_mean = 0, err2 = 0, pcrb = 0, trace = 0;
  size_t samples = 0;
  std::map<std::string, std::pair<double, double>> chi2;
  for (int s = 1; s <= seeds; ++s) {
    const SeedConsistency r = runConsistencySeed(std::uint64_t(s), opt);
    ASSERT_EQ(r.smoothed.size(), r.num_nodes);
    ASSERT_GE(r.online.size() + 1, r.num_nodes);
    for (const auto& kv : r.truth_chi2) chi2[kv.first].first += kv.second.first, chi2[kv.first].second += kv.second.second;
    nees_seed_mean += r.mean_nees_smoothed / seeds;
    online_seed_mean += r.mean_nees_online / seeds;
    for (const auto& x : r.smoothed) {
      ASSERT_TRUE(std::isfinite(x.nees));
      ASSERT_GT(x.pcrb_trace_m2, 0.0);
      err2 += x.err2_m2, pcrb += x.pcrb_trace_m2, trace += x.trace_m2, ++samples;
    }
  }
  // The range and bias random-walk factors against the simulated noise, at the truth: their whitened residuals are
  // independent draws (one per range, one increment per node interval), so sum / dof lies in the chi2(dof) / dof
  // interval (99 %): about [0.90, 1.10] for the 1275 ranges, [0.93, 1.07] for the 3000 bias increments. A range
  // sigma that the generator and the factor disagree on by 6 % or more fails it. Measured: 0.992 and 1.001.
  for (const char* kind : {"range", "bias_walk"}) {
    ASSERT_TRUE(chi2.count(kind)) << kind;
    const double dof = chi2[kind].second;
    const Interval b = neesAverageInterval(size_t(dof), 1, 0.99);
    EXPECT_GT(chi2[kind].first / dof, b.lo) << kind;
    EXPECT_LT(chi2[kind].first / dof, b.hi) << kind;
  }
  // Seeds are independent draws, but the nodes of one seed are not: neighbouring smoothed errors are almost the
  // same vector. The honest band for the mean over seeds of each seed's average NEES is then that of the average of
  // `seeds` chi2(3) samples (as if each seed gave one independent sample, the widest case): chi2(15) / 5, 95 %:
  // [1.25, 5.50]. An estimator whose covariance were 2x too small (NEES ~6) or 2x too large (~1.5 at the band's
  // edge) fails it.
  const Interval band = neesAverageInterval(seeds, 3, 0.95);
  EXPECT_GT(nees_seed_mean, band.lo);
  EXPECT_LT(nees_seed_mean, band.hi);
  EXPECT_GT(online_seed_mean, band.lo);
  EXPECT_LT(online_seed_mean, band.hi);
  // The smoothed covariance is the PCRB linearised at the estimate instead of at the truth: with a few-cm error
  // and metres to every base station the two agree to well under 10 % (measured: 0.0743 against 0.0751 m, 1 %).
  EXPECT_NEAR(std::sqrt(trace / samples), std::sqrt(pcrb / samples), 0.1 * std::sqrt(pcrb / samples));
  // ATE against the bound: ATE^2 / PCRB over 5 seeds is (for an efficient estimator) distributed at worst as
  // chi2(15) / 15 (same argument as above), so ATE / sqrt(PCRB) lies in [sqrt(6.26 / 15), sqrt(27.49 / 15)] =
  // [0.65, 1.35] at 95 %. The sample ATE can fall below sqrt(PCRB) by chance: the bound holds for the expected
  // squared error, not for 5 draws. Measured: 1.285.
  const double ratio = std::sqrt(err2 / pcrb);
  EXPECT_GT(ratio, std::sqrt(chiSquareQuantile(0.025, 3.0 * seeds) / (3.0 * seeds)));
  EXPECT_LT(ratio, std::sqrt(chiSquareQuantile(0.975, 3.0 * seeds) / (3.0 * seeds)));
}

TEST(Consistency, BandCatchesAWrongRangeSigma) {
  // The band above is not vacuous: ranges weighted as if their sigma were 0.5 m (the floor raised above the true
  // 0.18 m) make the covariance too large, and the seed-level NEES falls below the band (measured: 0.52 < 1.25).
  ConsistencyOptions opt;
  opt.stations = til::testing::paperStations(5);
  opt.duration_s = 10.0;
  opt.estimator.range_sigma_floor_m = 0.5;
  const int seeds = 5;
  double nees_seed_mean = 0;
  for (int s = 1; s <= seeds; ++s) nees_seed_mean += runConsistencySeed(std::uint64_t(s), opt).mean_nees_smoothed / seeds;
  EXPECT_LT(nees_seed_mean, neesAverageInterval(seeds, 3, 0.95).lo) << "NEES " << nees_seed_mean;
}
