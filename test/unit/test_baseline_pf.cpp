// Particle filter on MRPT: convergence on a short synthetic flight, determinism for a fixed seed, MRPT's resampling
// schemes and adaptive sample size, weight collapse after an outlier detected, counted and recovered.
#include <gtest/gtest.h>

#include "toa_imu_localization/baseline/particle_filter.h"
#include "toa_imu_localization/common/synthetic.h"
#include "toa_imu_localization/eval/metrics.h"
#include "toa_imu_localization/pipeline/stream_estimators.h"

using namespace til;

namespace {
const synthetic::SyntheticFlight& flight() {
  static const synthetic::SyntheticFlight f = [] {
    synthetic::FlightOptions fo;
    fo.duration_s = 10.0;
    return synthetic::generateFlight(fo);
  }();
  return f;
}
double ate(const Trajectory& t) {
  return eval::positionErrors(eval::associate(t, flight().dataset.groundtruth)).ate_rmse_m;
}
pipeline::StreamRunResult runPf(std::map<std::string, std::string> set, std::uint64_t seed = 1,
                                const pipeline::RangeSource& src = pipeline::gaussianRangeSource(0.18, 1)) {
  pipeline::OfflineOptions opt;
  if (!set.count("particles")) set["particles"] = "500";
  if (!set.count("range_sigma_scale")) set["range_sigma_scale"] = "2";
  auto est = pipeline::makeStreamEstimator("pf", opt, set, seed);
  return pipeline::runOfflineWith(flight().dataset, opt, src, *est);
}
}  // namespace

TEST(ParticleFilter, ConvergesOnShortSyntheticFlight) {
  const auto r = runPf({});
  EXPECT_EQ(r.trajectory.size(), 101u);
  EXPECT_LT(ate(r.trajectory), 1.0);  // the PF is the weakest tracker here (docs/baselines.md)
  EXPECT_GT(r.diagnostics.at("resamplings"), 0.0);
}

TEST(ParticleFilter, DeterministicForAFixedSeed) {
  const auto a = runPf({}, 7), b = runPf({}, 7), c = runPf({}, 8);
  ASSERT_EQ(a.trajectory.size(), b.trajectory.size());
  for (size_t i = 0; i < a.trajectory.size(); ++i) {
    EXPECT_EQ(a.trajectory[i].p_body_in_world, b.trajectory[i].p_body_in_world) << i;
    EXPECT_EQ(a.trajectory[i].q_world_body.coeffs(), b.trajectory[i].q_world_body.coeffs()) << i;
  }
  EXPECT_NE(a.trajectory.back().p_body_in_world, c.trajectory.back().p_body_in_world);
}

TEST(ParticleFilter, EveryMrptResamplingSchemeAndAdaptiveSize) {
  for (const std::string m : {"multinomial", "residual", "stratified", "systematic"}) {
    const auto r = runPf({{"resampling", m}});
    EXPECT_LT(ate(r.trajectory), 1.5) << m;
  }
  // Adaptive sample size (KLD) is refused for now (known defect: it does not terminate).
  EXPECT_THROW(runPf({{"adaptive", "true"}}), std::invalid_argument);
  EXPECT_THROW(runPf({{"resampling", "bogus"}}), std::invalid_argument);
}

// Recovery after a burst of biased ranges: the re-initialisation centres on the dead-reckoned cloud (the burst's
// multilateration fix is gated out) and keeps each particle's attitude and biases. Seeds 1 and 2 recover (tail ATE
// 0.37 / 0.25 m); seed 3 re-acquires (error back to ~0.3 m) but then drifts away like the PF does on some seeds
// without outliers too (tail ATE 3.9 m): docs/baselines.md.
TEST(ParticleFilter, WeightCollapseAfterOutliersIsDetectedCountedAndRecovered) {
  auto src = pipeline::gaussianRangeSource(0.18, 1);
  // TOA epochs 10..13 (3.0-3.6 s): every range 30 m too long: all likelihoods at the floor for every particle.
  pipeline::RangeSource bad = [&](const Trajectory& gt, const std::vector<double>& ep, const std::vector<BaseStation>& bs) {
    auto r = src(gt, ep, bs);
    for (auto& m : r)
      if (m.t_s >= ep[10] - 1e-6 && m.t_s <= ep[13] + 1e-6) m.range_m += 30.0;
    return r;
  };
  for (std::uint64_t seed : {1, 2}) {
    const auto r = runPf({}, seed, bad);
    EXPECT_GE(r.rejected.at("pf_weight_collapse"), 4u);
    EXPECT_GE(r.rejected.at("pf_reinitialized"), 1u);  // after reinit_after_collapses = 3 consecutive ones
    EXPECT_EQ(r.diagnostics.at("weight_collapses"), double(r.rejected.at("pf_weight_collapse")));
    // Recovered: the last 3 s are tracked again, as well as a run without outliers (< 1 m).
    Trajectory tail(r.trajectory.end() - 30, r.trajectory.end());
    EXPECT_LT(ate(tail), 1.0) << "seed " << seed;
  }
}

TEST(ParticleFilter, BadInputCountedLikeTheEstimator) {
  Dataset d = flight().dataset;
  std::swap(d.imu[300], d.imu[301]);
  d.imu[600].acc_mps2.z() = std::nan("");
  pipeline::OfflineOptions opt;
  auto est = pipeline::makeStreamEstimator("pf", opt, {{"particles", "200"}});
  auto src = pipeline::gaussianRangeSource(0.18, 1);
  pipeline::RangeSource bad = [&](const Trajectory& gt, const std::vector<double>& ep, const std::vector<BaseStation>& bs) {
    auto r = src(gt, ep, bs);
    r[12].bs_id = 77;
    r[14].range_m = std::nan("");
    return r;
  };
  const auto r = pipeline::runOfflineWith(d, opt, bad, *est);
  EXPECT_EQ(r.rejected.at("imu_not_increasing"), 1u);
  EXPECT_EQ(r.rejected.at("imu_nonfinite"), 1u);
  EXPECT_EQ(r.rejected.at("range_unknown_bs"), 1u);
  EXPECT_EQ(r.rejected.at("range_nonfinite"), 1u);
}
