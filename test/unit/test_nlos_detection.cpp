// NLOS detection (docs/measurement_models.md, "NLOS detection"): the signal layer's LOS truth reaches the
// estimator's input, each kernel's outlier decision (backend::Factor::downweighted), and precision / recall of the
// smoother's flags on a synthetic flight where a known share of the ranges is several metres late.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "toa_imu_localization/backend/range_factor.h"
#include "toa_imu_localization/sim/synthetic.h"
#include "toa_imu_localization/experiment/offline_run.h"
#include "toa_imu_localization/radio/toa_generator.h"
#include "helpers/stations.h"

using namespace til;

namespace {

const std::string kScenarioDir = std::string(TIL_SOURCE_DIR) + "/config/scenarios";

radio::ToaGeneratorConfig officeConfig() {
  radio::ToaGeneratorConfig c;
  c.scenario = radio::loadScenario(kScenarioDir, "inh_mixed_office_400mhz");
  c.mode = radio::DetectionMode::kRefined;
  c.seed = 1;
  c.base_stations = til::testing::paperStations();
  return c;
}

const synthetic::SyntheticFlight& flight30() {
  static const synthetic::SyntheticFlight f = [] {
    synthetic::FlightOptions fo;
    fo.duration_s = 30.0;
    return synthetic::generateFlight(fo);
  }();
  return f;
}

// Gaussian ranges (sigma 0.1 m) with LOS truth; every range with a seeded 15 % chance is NLOS: 3-8 m late, i.e.
// 30-80 sigma. Its reported sigma stays the LOS one, as a detector that cannot tell would report it.
pipeline::RangeSource lateNlosSource(std::size_t* num_nlos) {
  const auto base = pipeline::gaussianRangeSource(0.1, 7);
  return [base, num_nlos](const Trajectory& gt, const std::vector<double>& epochs,
                          const std::vector<StationConfig>& stations) {
    auto r = base(gt, epochs, stations);
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    *num_nlos = 0;
    for (auto& m : r) {
      const bool nlos = u(rng) < 0.15;
      const double late = 3.0 + 5.0 * u(rng);
      m.los_truth = nlos ? LosTruth::kNlos : LosTruth::kLos;
      if (nlos) m.range_m += late, ++*num_nlos;
    }
    return r;
  };
}

struct NlosRun {
  pipeline::OfflineResult res;
  std::size_t verdicts = 0, gated = 0, num_nlos = 0;
};

NlosRun runWith(const std::string& kernel, double gate_sigmas) {
  pipeline::OfflineOptions opt;
  opt.stations = til::testing::paperStations();
  opt.estimator.range_robust_kernel = kernel;
  opt.estimator.range_gate_sigmas = gate_sigmas;
  NlosRun out;
  const auto src = lateNlosSource(&out.num_nlos);
  out.res = pipeline::runOffline(flight30().dataset, opt, src, {}, [&](const pipeline::Estimator& est) {
    const auto v = est.rangeVerdicts();
    out.verdicts = v.size();
    for (const auto& x : v) out.gated += x.gated;
    EXPECT_EQ(out.gated, est.rangesGated());  // the verdicts' gated ranges are the gate's count
  });
  return out;
}

void expectCountsAddUp(const pipeline::NlosDetection& d, std::size_t with_truth) {
  std::printf("  ranges with truth %zu: tp %zu fp %zu fn %zu tn %zu, precision %.4f recall %.4f\n", d.ranges_with_truth,
              d.true_positive, d.false_positive, d.false_negative, d.true_negative, d.precision(), d.recall());
  EXPECT_EQ(d.ranges_with_truth, with_truth);
  EXPECT_EQ(d.true_positive + d.false_positive + d.false_negative + d.true_negative, d.ranges_with_truth);
}

}  // namespace

TEST(NlosDetection, GeneratorCarriesTheLinkStateIntoTheMeasurement) {
  // InH office at 400 MHz over a circle through the room: the environment blocks some links for part of it
  // (test_radio_realistic), so both states occur and each must be the report's own.
  radio::ToaGeneratorConfig c = officeConfig();
  radio::ToaGenerator toa(c);
  c.scenario.measurement_type = MeasurementType::kTdoa;
  c.scenario.tdoa_reference_bs = 5;
  radio::ToaGenerator tdoa(c);
  int los = 0, nlos = 0, tdoa_nlos = 0;
  for (int k = 0; k < 60; ++k) {
    const double a = 0.1 * k;
    const Vec3 p(1.8 * std::cos(a), 0.4 + 2.5 * std::sin(a), 1.3);
    const double t = 100.0 + 0.2 * k;
    const auto reports = toa.generateReports(t, p, Vec3::Zero());
    for (const auto& r : reports) {
      EXPECT_EQ(r.meas.los_truth, r.los ? LosTruth::kLos : LosTruth::kNlos) << "BS" << r.meas.bs_id << " t " << t;
      (r.los ? los : nlos)++;
    }
    // generateEpoch (what the offline range source uses) hands out the same measurements.
    const auto epoch = toa.generateEpoch(t, p, Vec3::Zero());
    ASSERT_EQ(epoch.size(), reports.size());
    for (size_t i = 0; i < epoch.size(); ++i) EXPECT_EQ(epoch[i].los_truth, reports[i].meas.los_truth);
    // A TDOA is NLOS if its own link or the reference's is.
    for (const auto& r : tdoa.generateReports(t, p, Vec3::Zero())) {
      const bool both = reports[size_t(r.meas.bs_id - 1)].los && reports[4].los;
      EXPECT_EQ(r.meas.los_truth, both ? LosTruth::kLos : LosTruth::kNlos) << "BS" << r.meas.bs_id << " t " << t;
      tdoa_nlos += !both;
    }
  }
  EXPECT_GT(los, 0);
  EXPECT_GT(nlos, 0);
  EXPECT_GT(tdoa_nlos, 0);
  // Ranges that no source labelled stay unknown.
  EXPECT_EQ(RangeMeasurement().los_truth, LosTruth::kUnknown);
}

TEST(NlosDetection, EachKernelFlagsBeyondItsThreshold) {
  using namespace backend;
  Values x;
  x.insert(X(0), Variable::pose(Mat3::Identity(), Vec3::Zero()));
  x.insert(L(1), Variable::vec3(Vec3(10.0, 0.0, 0.0)));
  // Residual = range - 10 m, sigma 0.1 m: 0.29 m is 2.9 sigma, 0.31 m is 3.1 sigma.
  auto factor = [&](double range, const RobustKernel& k) {
    RangeFactor f(X(0), L(1), range, 0.1);
    f.setRobustKernel(k);
    return f.downweighted(x);
  };
  for (const RobustKernel& k : {RobustKernel::huber(3.0), RobustKernel::cauchy(3.0)}) {
    EXPECT_FALSE(factor(10.29, k));
    EXPECT_TRUE(factor(10.31, k));
    EXPECT_TRUE(factor(9.69, k));  // early ranges are outliers too
  }
  EXPECT_FALSE(factor(15.0, RobustKernel::none()));  // no kernel: nothing is down-weighted
  // Max-mixture (w 0.05, s 1000, mu 0): NLOS where b^2/2 > b^2/(2 s^2) + log s - log(w / (1 - w)), i.e.
  // |b| > 4.437 sigma for these parameters.
  const RobustKernel mm = RobustKernel::maxMixture(0.05, 1000.0, 0.0);
  EXPECT_FALSE(factor(10.0 + 0.1 * 4.40, mm));
  EXPECT_TRUE(factor(10.0 + 0.1 * 4.47, mm));
}

TEST(NlosDetection, DefaultProtectionFindsLateRanges) {
  const NlosRun r = runWith("huber", 6.0);
  ASSERT_GT(r.num_nlos, 80u);  // 30 s x 5 Hz x 5 BSs x 15 %: about 110 late ranges
  // Every range that reached the estimator has a verdict and LOS truth; the input checks drop none of these.
  EXPECT_GT(r.verdicts, r.res.ranges.size() * 95 / 100);
  for (const auto* d : {&r.res.nlos_final, &r.res.nlos_online}) {
    expectCountsAddUp(*d, r.verdicts);
    // A 3-8 m late range is 30-80 sigma off: the 6-sigma gate (prediction std of centimetres with 5 BSs) or the
    // 3-sigma Huber threshold catches it unless the estimate itself is metres off, which it is not here.
    EXPECT_GT(d->recall(), 0.97);
    // A LOS range is flagged only beyond 3 sigma: 0.27 % of Gaussian LOS ranges, about 1.5 % of the flags at this
    // NLOS share; 0.95 leaves room for LOS residuals pulled by the down-weighted (not removed) late ones.
    EXPECT_GT(d->precision(), 0.95);
  }
  EXPECT_GT(r.gated, 0u);  // the online decision is mostly the gate's
}

TEST(NlosDetection, HuberAloneFindsLateRanges) {
  // No gate: every flag is the kernel's, at the estimate.
  const NlosRun r = runWith("huber", 0.0);
  EXPECT_EQ(r.gated, 0u);
  for (const auto* d : {&r.res.nlos_final, &r.res.nlos_online}) {
    expectCountsAddUp(*d, r.verdicts);
    EXPECT_GT(d->recall(), 0.97);     // 30-80 sigma against the 3-sigma threshold
    EXPECT_GT(d->precision(), 0.95);  // as with the gate (above)
  }
}

TEST(NlosDetection, MaxMixtureFindsLateRanges) {
  const NlosRun r = runWith("max_mixture", 6.0);
  for (const auto* d : {&r.res.nlos_final, &r.res.nlos_online}) {
    expectCountsAddUp(*d, r.verdicts);
    EXPECT_GT(d->recall(), 0.97);     // as with Huber: 30-80 sigma is far beyond the 4.4-sigma switch
    EXPECT_GT(d->precision(), 0.98);  // a LOS range switches beyond 4.4 sigma only (1e-5 of them)
  }
}

TEST(NlosDetection, NothingIsFlaggedWithoutKernelAndGate) {
  const NlosRun r = runWith("none", 0.0);
  const auto& d = r.res.nlos_final;
  expectCountsAddUp(d, r.verdicts);
  EXPECT_EQ(d.true_positive + d.false_positive, 0u);
  EXPECT_TRUE(std::isnan(d.precision()));  // nothing flagged: no precision
  EXPECT_EQ(d.recall(), 0.0);
  // Every late range that reached the estimator is missed (a few may have been dropped by the input checks).
  EXPECT_LE(d.false_negative, r.num_nlos);
  EXPECT_GE(d.false_negative + (r.res.ranges.size() - r.verdicts), r.num_nlos);
}

TEST(NlosDetection, RangesWithoutTruthAreNotCounted) {
  pipeline::OfflineOptions opt;
  opt.stations = til::testing::paperStations();
  opt.duration_s = 10.0;
  const auto res = pipeline::runOffline(flight30().dataset, opt, pipeline::gaussianRangeSource(0.1, 7));
  EXPECT_GT(res.num_range_factors, 0u);
  EXPECT_EQ(res.nlos_final.ranges_with_truth, 0u);
  EXPECT_TRUE(std::isnan(res.nlos_final.precision()));
  EXPECT_TRUE(std::isnan(res.nlos_final.recall()));
}
