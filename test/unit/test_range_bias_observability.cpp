// Range-bias states on white Gaussian ranges (docs/measurement_models.md, "Range-bias states"): what they cost is
// the information the model takes away, not an estimator defect. The posterior Cramer-Rao bound of the graph with
// the bias states (experiment/consistency.h, now covering them) against the bound without; the estimator against
// its bound. Short synthetic flights (5 seeds x 10 s, the five stations of config/base_stations.yaml).
#include <gtest/gtest.h>

#include <cmath>

#include "helpers/stations.h"
#include "toa_imu_localization/experiment/consistency.h"

using namespace til;
using namespace til::pipeline;

namespace {

struct Pooled {
  double err2 = 0, pcrb = 0, err2_z = 0, pcrb_z = 0;
  size_t n = 0;
  double ate() const { return std::sqrt(err2 / n); }
  double sqrtPcrb() const { return std::sqrt(pcrb / n); }
  double sqrtPcrbZ() const { return std::sqrt(pcrb_z / n); }
};

constexpr int kSeeds = 5;

Pooled run(const std::string& model, double sigma_m = 0.5, double walk = EstimatorParams{}.range_bias_walk) {
  ConsistencyOptions opt;
  opt.stations = til::testing::paperStations(5);
  opt.duration_s = 10.0;
  opt.estimator.range_bias_model = model;
  opt.estimator.range_bias_sigma_m = sigma_m;
  opt.estimator.range_bias_walk = walk;
  Pooled p;
  for (int s = 1; s <= kSeeds; ++s) {
    const SeedConsistency r = runConsistencySeed(std::uint64_t(s), opt);
    for (const auto& x : r.smoothed) {
      EXPECT_GT(x.pcrb_z_m2, 0.0);
      EXPECT_LE(x.pcrb_z_m2, x.pcrb_trace_m2);
      p.err2 += x.err2_m2, p.pcrb += x.pcrb_trace_m2, p.err2_z += x.err_z_m2, p.pcrb_z += x.pcrb_z_m2, ++p.n;
    }
  }
  return p;
}

// The graph without bias states, run once for both tests.
const Pooled& noBiasStates() {
  static const Pooled p = run("none");
  return p;
}

}  // namespace

TEST(RangeBiasObservability, PinnedBiasStatesChangeNeitherBoundNorEstimate) {
  // Constant biases with a 0.1 mm prior carry no freedom against ranges of 0.18 m: the graph is the one without
  // them. Bound and estimate agree to 1 % (measured: equal to the 4 digits printed, 0.0751 m and 0.0963 m).
  const Pooled& none = noBiasStates();
  const Pooled pinned = run("constant", 1e-4);
  ASSERT_EQ(none.n, pinned.n);
  EXPECT_NEAR(pinned.sqrtPcrb(), none.sqrtPcrb(), 0.01 * none.sqrtPcrb());
  EXPECT_NEAR(pinned.ate(), none.ate(), 0.01 * none.ate());
}

TEST(RangeBiasObservability, WalkingBiasesLowerTheBoundMostlyInHeightAndTheEstimatorStaysAtIt) {
  // A random walk per station (0.02 m/sqrt(s), the default before 0.002) lets the biases follow beta_i = -u_i . dp of a slowly
  // moving position offset dp (u_i the line-of-sight unit vectors, nearly constant over the flight), so the ranges
  // stop holding the position. The bound with the states is above the one without: measured 0.137 m against
  // 0.075 m (x 1.82) after 10 s, x 3.5 after 60 s (docs/measurement_models.md); 1.4 leaves room for the seeds.
  const Pooled& none = noBiasStates();
  const Pooled walk = run("random_walk", 0.5, 0.02);
  EXPECT_GT(walk.sqrtPcrb(), 1.4 * none.sqrtPcrb()) << walk.sqrtPcrb() << " vs " << none.sqrtPcrb();
  // Height carries most of it: the stations' line-of-sight vectors have vertical components of 0.07-0.39 only
  // (stations 1-5 m above the flight, 10-40 m away), so a height offset costs the bias walk least. Measured: the
  // height variance is 70 % of the bound's trace (without bias states also about 70 %, so also assert the growth).
  EXPECT_GT(walk.pcrb_z / walk.pcrb, 0.5);
  EXPECT_GT(walk.sqrtPcrbZ(), 1.4 * none.sqrtPcrbZ());
  // The estimator reaches that bound and does not lose more: for an efficient estimator ATE^2 / PCRB over 5 seeds
  // is at worst chi2(15) / 15 (test_consistency.cpp), so ATE / sqrt(PCRB) < sqrt(27.49 / 15) = 1.35 at 97.5 %.
  // The truth (no bias at all) is a favourable draw of the bias prior, so the ratio may well be lower (measured
  // 0.81); a solver that mishandled the bias variables (relinearisation, ordering) would exceed it.
  EXPECT_LT(walk.ate() / walk.sqrtPcrb(), std::sqrt(chiSquareQuantile(0.975, 3.0 * kSeeds) / (3.0 * kSeeds)));
}

TEST(RangeBiasObservability, DefaultWalkCostsNoMoreThanConstantBiases) {
  // The default walk (EstimatorParams::range_bias_walk) is slow enough that the biases cannot follow a drifting
  // position within the flight: its bound is within 5 % of constant biases (measured after 10 s: 0.1125 against
  // 0.1122 m, 0.3 %; after 60 s 2.5 %, docs/measurement_models.md). The former default, 0.02 m/sqrt(s), is 22 % above
  // after 10 s (0.137 m) and 2.2x after 60 s, and fails this.
  const double walk = EstimatorParams{}.range_bias_walk;
  const Pooled constant = run("constant");
  const Pooled walking = run("random_walk", 0.5, walk);
  EXPECT_LT(walking.sqrtPcrb(), 1.05 * constant.sqrtPcrb()) << "walk " << walk << ": " << walking.sqrtPcrb() << " vs "
                                                             << constant.sqrtPcrb();
}
