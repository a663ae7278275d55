// Particle filter on MRPT: convergence on a short synthetic flight, determinism for a fixed seed, MRPT's resampling
// schemes and adaptive sample size, weight collapse after an outlier detected, counted and recovered.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <map>

#include "toa_imu_localization/estimation/particle_filter.h"
#include "toa_imu_localization/sim/synthetic.h"
#include "toa_imu_localization/eval/metrics.h"
#include "toa_imu_localization/experiment/offline_run.h"
#include "helpers/stations.h"

using namespace til;

namespace {
// ATE bound of the default (Rao-Blackwellised) filter on the 10 s flight with 0.18 m Gaussian ranges and 5 BSs:
// 0.20-0.22 m over filter seeds 1-5 (printed by ConvergesOnShortSyntheticFlight); the bound leaves room for other
// seeds and platforms' floating point, and still fails a filter that loses the track or only dead-reckons.
constexpr double RB_TOL = 0.3;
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
  opt.stations = til::testing::paperStations();
  if (!set.count("particles")) set["particles"] = "500";
  if (!set.count("range_sigma_scale")) set["range_sigma_scale"] = "2";
  auto est = pipeline::makeStreamEstimator("pf", opt, set, seed);
  return pipeline::runOfflineWith(flight().dataset, opt, src, *est);
}
}  // namespace

TEST(ParticleFilter, ConvergesOnShortSyntheticFlight) {
  const auto r = runPf({});
  EXPECT_EQ(r.trajectory.size(), 101u);
  std::printf("rao_blackwellized ATE %.3f m\n", ate(r.trajectory));
  for (std::uint64_t seed : {2, 3, 4, 5}) std::printf("  filter seed %d: ATE %.3f m\n", int(seed), ate(runPf({}, seed).trajectory));
  EXPECT_LT(ate(r.trajectory), RB_TOL);
  EXPECT_GT(r.diagnostics.at("resamplings"), 0.0);
  // The plain bootstrap filter over the full state is the weaker tracker (docs/baselines.md).
  const auto s = runPf({{"model", "sir"}, {"acc_noise", "0.3"}});  // its own tuned process noise
  std::printf("sir ATE %.3f m\n", ate(s.trajectory));
  EXPECT_LT(ate(s.trajectory), 1.0);
  EXPECT_THROW(runPf({{"model", "bogus"}}), std::invalid_argument);
}

// TDOA: the same flight with each epoch's ranges turned into differences against BS 1 (four per epoch, sigma
// sqrt(2) x 0.18 m): the filter weights by the range-difference likelihood and tracks within the TOA bound's 1.5x
// (four differences carry less than five ranges: the common-mode direction is gone). Without the TDOA model every
// difference would be refused (range_type_unsupported) and the filter would dead-reckon the IMU.
TEST(ParticleFilter, TracksOnRangeDifferences) {
  const pipeline::RangeSource toa = pipeline::gaussianRangeSource(0.18, 1);
  const pipeline::RangeSource tdoa = [toa](const Trajectory& gt, const std::vector<double>& epochs,
                                           const std::vector<StationConfig>& st) {
    std::vector<RangeMeasurement> in = toa(gt, epochs, st), out;
    std::map<double, const RangeMeasurement*> ref;  // BS 1's range of each epoch
    for (const auto& r : in)
      if (r.bs_id == 1) ref[r.t_s] = &r;
    for (const auto& r : in) {
      const auto it = ref.find(r.t_s);
      if (r.bs_id == 1 || it == ref.end()) continue;
      RangeMeasurement d = r;
      d.type = MeasurementType::kTdoa;
      d.ref_bs_id = 1;
      d.range_m = r.range_m - it->second->range_m;
      d.sigma_m = std::hypot(r.sigma_m, it->second->sigma_m);
      out.push_back(d);
    }
    return out;
  };
  const auto r = runPf({}, 1, tdoa);
  EXPECT_EQ(r.rejected.count("range_type_unsupported"), 0u);
  std::printf("TDOA ATE %.3f m\n", ate(r.trajectory));
  EXPECT_LT(ate(r.trajectory), 1.5 * RB_TOL);
}

// The Rao-Blackwellised particles carry a proper Gaussian over position, velocity and accelerometer bias: symmetric
// positive definite, tightened by the ranges (below the initial spread after 10 s of 0.18 m ranges), and the total
// position covariance (spread of the means + mean of the covariances) is consistent with the actual error.
TEST(ParticleFilter, RaoBlackwellisedParticlesCarryAConsistentCovariance) {
  pipeline::OfflineOptions opt;
  opt.stations = til::testing::paperStations();
  baseline::PfParams P;
  P.input.base_stations = til::testing::paperPositions();
  P.particles = 300;
  baseline::ParticleFilter pf(P);
  auto src = pipeline::gaussianRangeSource(0.18, 1);
  const auto r = pipeline::runOfflineWith(flight().dataset, opt, src, pf);
  ASSERT_EQ(r.trajectory.size(), 101u);
  const auto ps = pf.particles();
  const auto w = pf.weights();
  const auto m = pf.mean();
  Mat3 C = Mat3::Zero();
  for (size_t i = 0; i < ps.size(); ++i) {
    EXPECT_LT((ps[i].P - ps[i].P.transpose()).norm(), 1e-12);
    Eigen::SelfAdjointEigenSolver<Mat9> es(ps[i].P);
    EXPECT_GT(es.eigenvalues().minCoeff(), 0.0) << i;
    const Vec3 d = ps[i].p - m.pose.p_body_in_world;
    C += w[i] * (d * d.transpose() + ps[i].P.block<3, 3>(0, 0));
  }
  // Horizontal position sigma: well below the 1 m the initial velocity spread alone would give over 10 s, and
  // above 1 cm (ranges of 0.18 m cannot pin the position tighter with 5 stations).
  EXPECT_LT(std::sqrt(C(0, 0)), 0.5);
  EXPECT_GT(std::sqrt(C(0, 0)), 0.01);
  // The error at the end against ground truth, normalised by this covariance (NEES, 3 dof): a consistent filter
  // has E[NEES] = 3; 25 is far in the chi2(3) tail (p < 1e-4), so only a badly overconfident filter fails.
  const auto& gt = flight().dataset.groundtruth;
  auto it = std::min_element(gt.begin(), gt.end(), [&](const auto& a, const auto& b) {
    return std::abs(a.t_s - m.t_s) < std::abs(b.t_s - m.t_s);
  });
  const Vec3 e = m.pose.p_body_in_world - it->p_body_in_world;
  std::printf("position sigma %.3f %.3f %.3f m, NEES %.2f\n", std::sqrt(C(0, 0)), std::sqrt(C(1, 1)), std::sqrt(C(2, 2)),
              e.dot(C.ldlt().solve(e)));
  EXPECT_LT(e.dot(C.ldlt().solve(e)), 25.0) << "error " << e.transpose() << " sigma " << C.diagonal().cwiseSqrt().transpose();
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
  EXPECT_THROW(runPf({{"resampling", "bogus"}}), std::invalid_argument);
}

// KLD-sampling: the particle count follows the cloud's spread within [kld_min, kld_max]. With 200 particles and a
// 5000 maximum it asks for more draws than there are particles, the case MRPT's computeResampling cannot serve in
// one call (it looped forever before the draws were batched).
TEST(ParticleFilter, AdaptiveSampleSizeStaysWithinItsBoundsAndTracks) {
  const auto r = runPf({{"adaptive", "true"}, {"particles", "200"}, {"kld_min_particles", "100"},
                        {"kld_max_particles", "5000"}});
  ASSERT_EQ(r.trajectory.size(), 101u);
  const double n = r.diagnostics.at("particles_mean");
  EXPECT_GE(n, 100.0);
  EXPECT_LE(n, 5000.0);
  std::printf("KLD: mean particle count %.1f, ATE %.3f m\n", n, ate(r.trajectory));
  EXPECT_NE(n, 200.0);  // it did adapt
  EXPECT_LT(ate(r.trajectory), RB_TOL);
  // A coarser grid means fewer occupied bins, hence fewer particles (Fox 2003's bound grows with the bin count).
  const auto c = runPf({{"adaptive", "true"}, {"particles", "200"}, {"kld_min_particles", "100"},
                        {"kld_max_particles", "5000"}, {"kld_bin_m", "1.0"}});
  std::printf("KLD, 1 m bins: mean particle count %.1f\n", c.diagnostics.at("particles_mean"));
  EXPECT_LT(c.diagnostics.at("particles_mean"), n);
}

// Recovery after a burst of biased ranges: the re-initialisation centres on the dead-reckoned cloud (the burst's
// multilateration fix is gated out) and keeps each particle's attitude and biases. Seeds 1-4 recover to about the
// clean run's error (printed; docs/baselines.md). Tail bound 1 m: well above the clean runs' ~0.25 m, far below the
// 30 m bias, so it separates "re-acquired" from "lost".
TEST(ParticleFilter, WeightCollapseAfterOutliersIsDetectedCountedAndRecovered) {
  auto src = pipeline::gaussianRangeSource(0.18, 1);
  // TOA epochs 10..13 (3.0-3.6 s): every range 30 m too long: all likelihoods at the floor for every particle.
  pipeline::RangeSource bad = [&](const Trajectory& gt, const std::vector<double>& ep, const std::vector<StationConfig>& bs) {
    auto r = src(gt, ep, bs);
    for (auto& m : r)
      if (m.t_s >= ep[10] - 1e-6 && m.t_s <= ep[13] + 1e-6) m.range_m += 30.0;
    return r;
  };
  for (std::uint64_t seed : {1, 2, 3, 4}) {
    const auto r = runPf({}, seed, bad);
    EXPECT_GE(r.rejected.at("pf_weight_collapse"), 4u);
    EXPECT_GE(r.rejected.at("pf_reinitialized"), 1u);  // after reinit_after_collapses = 3 consecutive ones
    EXPECT_EQ(r.diagnostics.at("weight_collapses"), double(r.rejected.at("pf_weight_collapse")));
    // Recovered: the last 3 s are tracked again, as well as a run without outliers (< 1 m).
    Trajectory tail(r.trajectory.end() - 30, r.trajectory.end());
    std::printf("seed %d: %zu collapses, %zu re-initialisations, tail ATE %.3f m, whole %.3f m (clean run %.3f m)\n",
                int(seed), r.rejected.at("pf_weight_collapse"), r.rejected.at("pf_reinitialized"), ate(tail),
                ate(r.trajectory), ate(runPf({}, seed).trajectory));
    EXPECT_LT(ate(tail), 1.0) << "seed " << seed;
  }
}

TEST(ParticleFilter, BadInputCountedLikeTheEstimator) {
  Dataset d = flight().dataset;
  std::swap(d.imu[300], d.imu[301]);
  d.imu[600].acc_mps2.z() = std::nan("");
  pipeline::OfflineOptions opt;
  opt.stations = til::testing::paperStations();
  auto est = pipeline::makeStreamEstimator("pf", opt, {{"particles", "200"}});
  auto src = pipeline::gaussianRangeSource(0.18, 1);
  pipeline::RangeSource bad = [&](const Trajectory& gt, const std::vector<double>& ep, const std::vector<StationConfig>& bs) {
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
