// TOA generator: configuration loading and errors, determinism and stream independence, geometry, channel.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>

#include "toa_imu_localization/radio/toa_generator.h"
#include "helpers/stations.h"

using namespace til;
using namespace til::radio;

namespace {

const std::string kScenarioDir = std::string(TIL_SOURCE_DIR) + "/config/scenarios";

// A short synthetic track (10 s, circle of 1.5 m radius at 1 m height, 200 Hz ground truth).
Trajectory circle(double seconds = 10.0) {
  Trajectory t;
  for (int i = 0; i <= seconds * 200; ++i) {
    StampedPose p;
    p.t_s = 100.0 + i / 200.0;
    const double a = 0.3 * p.t_s;
    p.p_body_in_world = Vec3(1.5 * std::cos(a), 1.5 * std::sin(a), 1.0 + 0.2 * std::sin(2 * a));
    t.push_back(p);
  }
  return t;
}

ToaGeneratorConfig config(const std::string& scenario, DetectionMode mode, std::uint64_t seed) {
  ToaGeneratorConfig c;
  c.scenario = loadScenario(kScenarioDir, scenario);
  c.mode = mode;
  c.seed = seed;
  c.base_stations = til::testing::paperStations();
  return c;
}

bool bitEqual(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

bool mentions(const std::string& msg, const std::string& key) { return msg.find(key) != std::string::npos; }

std::string errorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(RadioGenerator, ScenarioFilesLoadWithTableIValues) {
  const auto names = knownScenarioNames(kScenarioDir);
  for (const char* paper : {"quadriga_industrial_los", "3gpp_38901_indoor_los", "mmmagic_indoor_los"})
    EXPECT_NE(std::find(names.begin(), names.end(), paper), names.end()) << paper;
  const auto ind = loadScenario(kScenarioDir, "quadriga_industrial_los");
  EXPECT_DOUBLE_EQ(ind.prs.scs_khz, 30);
  EXPECT_DOUBLE_EQ(ind.channel.carrier_ghz, 5);
  const auto g = loadScenario(kScenarioDir, "3gpp_38901_indoor_los");
  EXPECT_DOUBLE_EQ(g.prs.scs_khz, 60);
  EXPECT_DOUBLE_EQ(g.channel.carrier_ghz, 28);
  const auto mm = loadScenario(kScenarioDir, "mmmagic_indoor_los");
  EXPECT_DOUBLE_EQ(mm.prs.scs_khz, 120);
  EXPECT_DOUBLE_EQ(mm.channel.carrier_ghz, 78);
  for (const auto* s : {&ind, &g, &mm}) {
    EXPECT_EQ(s->prs.num_rb, 275);
    EXPECT_EQ(s->prs.comb_size, 6);
    EXPECT_EQ(s->prs.num_symbols, 6);
    EXPECT_DOUBLE_EQ(s->snr_db, 10.0);
  }
}

TEST(RadioGenerator, DefaultDeploymentIsValidForEveryScenario) {
  const auto bss = til::testing::paperStations();
  for (const auto& name : knownScenarioNames(kScenarioDir))
    EXPECT_TRUE(validateBaseStations(bss, loadScenario(kScenarioDir, name).prs).empty()) << name;
  EXPECT_FALSE(validateBaseStations({}, PrsConfig()).empty());  // no station at all is an error
}

TEST(RadioGenerator, CombOffsetIsCheckedAgainstTheScenarioCombSize) {
  auto bss = til::testing::paperStations();
  bss[4].comb_offset = 7;  // valid in a deployment file (< 12), not with the scenarios' comb size 6
  PrsConfig prs;
  prs.comb_size = 6;
  const auto p = validateBaseStations(bss, prs);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_TRUE(mentions(p[0], "BS5: comb_offset = 7: must be in 0..5")) << p[0];
}

TEST(RadioGenerator, UnknownScenarioNameListsKnownOnes) {
  const std::string e = errorOf([] { loadScenario(kScenarioDir, "mmmagic_outdoor"); });
  EXPECT_TRUE(mentions(e, "scenario = 'mmmagic_outdoor'")) << e;
  EXPECT_TRUE(mentions(e, "mmmagic_indoor_los")) << e;
}

TEST(RadioGenerator, BadYamlReportsEveryProblem) {
  const std::string path = std::string(TIL_BINARY_DIR) + "/bad_scenario.yaml";
  {
    std::ofstream f(path);
    f << "snr_db: .nan\ncomb_size: 6\nnum_symbols: 4\nnum_rb: 400\nthreshold_rel_peak_db: abc\ntypo_key: 1\n";
  }
  const std::string e = errorOf([&] { loadScenarioFile(path); });
  for (const char* key : {"snr_db", "num_symbols", "num_rb", "threshold_rel_peak_db", "typo_key"})
    EXPECT_TRUE(mentions(e, key)) << key << " not named in:\n" << e;
}

TEST(RadioGenerator, InvalidValuesAreRejectedAtConstruction) {
  auto c = config("mmmagic_indoor_los", DetectionMode::kPaper, 1);
  c.scenario.snr_db = -3.0;
  EXPECT_TRUE(mentions(errorOf([&] { ToaGenerator g(c); }), "snr_db"));
  c.scenario.snr_db = std::nan("");
  EXPECT_TRUE(mentions(errorOf([&] { ToaGenerator g(c); }), "snr_db"));
  c = config("mmmagic_indoor_los", DetectionMode::kPaper, 1);
  c.scenario.max_range_m = 200.0;  // 667 ns > 586 ns CP at 120 kHz
  EXPECT_TRUE(mentions(errorOf([&] { ToaGenerator g(c); }), "cyclic prefix"));
  c = config("mmmagic_indoor_los", DetectionMode::kPaper, 1);
  c.base_stations[1].comb_offset = c.base_stations[0].comb_offset;
  c.base_stations[1].prs_id = c.base_stations[0].prs_id;
  EXPECT_TRUE(mentions(errorOf([&] { ToaGenerator g(c); }), "separable"));
}

TEST(RadioGenerator, BsAtReceiverIsAnErrorBeforeTheRun) {
  auto c = config("mmmagic_indoor_los", DetectionMode::kPaper, 1);
  c.base_stations[2].bs.p_in_world = Vec3(1.5 * std::cos(0.3 * 100.0), 1.5 * std::sin(0.3 * 100.0), 1.0);
  ToaGenerator g(c);
  const std::string e = errorOf([&] { g.generateSeries(circle(1.0)); });
  EXPECT_TRUE(mentions(e, "BS3 is at the receiver position")) << e;
  EXPECT_THROW(g.generateEpoch(0.0, c.base_stations[2].bs.p_in_world, Vec3::Zero()), std::invalid_argument);
}

TEST(RadioGenerator, SameSeedBitIdenticalDifferentSeedDifferent) {
  const auto gt = circle();
  ToaGenerator a(config("3gpp_38901_indoor_los", DetectionMode::kRefined, 5));
  ToaGenerator b(config("3gpp_38901_indoor_los", DetectionMode::kRefined, 5));
  ToaGenerator c(config("3gpp_38901_indoor_los", DetectionMode::kRefined, 6));
  const auto ra = a.generateSeries(gt), rb = b.generateSeries(gt), rc = c.generateSeries(gt);
  ASSERT_EQ(ra.size(), 51u * 5u);  // 10 s at 5 Hz, both ends included
  int differ = 0;
  for (size_t i = 0; i < ra.size(); ++i) {
    ASSERT_TRUE(bitEqual(ra[i].range_m, rb[i].range_m)) << i;
    ASSERT_TRUE(bitEqual(ra[i].sigma_m, rb[i].sigma_m)) << i;
    differ += !bitEqual(ra[i].range_m, rc[i].range_m);
  }
  EXPECT_GT(differ, static_cast<int>(ra.size()) / 2);  // another seed: other noise on (nearly) every epoch
}

TEST(RadioGenerator, BsStreamsAreIndependentOfTheBsSetAndCallOrder) {
  const auto track = sampleTrajectory(circle(2.0), 5.0);
  auto c5 = config("mmmagic_indoor_los", DetectionMode::kRefined, 9);
  auto c1 = c5;
  c1.base_stations = {c5.base_stations[3]};  // BS4 alone
  ToaGenerator g5(c5), g1(c1);
  for (auto it = track.rbegin(); it != track.rend(); ++it) {  // reverse order for g1: order must not matter
    const auto m1 = g1.generateEpoch(it->t_s, it->p_rx_in_world, it->v_rx_in_world);
    const auto m5 = g5.generateEpoch(it->t_s, it->p_rx_in_world, it->v_rx_in_world);
    ASSERT_EQ(m1[0].bs_id, 4);
    EXPECT_TRUE(bitEqual(m1[0].range_m, m5[3].range_m)) << "t " << it->t_s;
  }
}

TEST(RadioGenerator, SampledTrajectoryAndDifferencedVelocity) {
  const auto gt = circle();
  const auto tr = sampleTrajectory(gt, 5.0);
  ASSERT_EQ(tr.size(), 51u);
  EXPECT_DOUBLE_EQ(tr[0].t_s, 100.0);
  for (const auto& s : tr) {
    const double a = 0.3 * s.t_s;
    // Linear interpolation between 5 ms samples on a 1.5 m circle: chord error < r (w dt)^2 / 8 ~ 4e-7 m.
    EXPECT_NEAR((s.p_rx_in_world - Vec3(1.5 * std::cos(a), 1.5 * std::sin(a), 1.0 + 0.2 * std::sin(2 * a))).norm(), 0.0, 1e-5);
    // Differenced velocity of consecutive 200 Hz poses: speed 0.45 m/s; O(w dt) = 1.5e-3 relative.
    EXPECT_NEAR(s.v_rx_in_world.head<2>().norm(), 0.45, 0.002);
  }
}

TEST(RadioGenerator, AntennaOffsetIsComposedWithThePose) {
  Trajectory gt = circle(1.0);
  for (auto& p : gt) p.q_world_body = Quat(Eigen::AngleAxisd(M_PI / 2, Vec3::UnitZ()));
  const auto tr = sampleTrajectory(gt, 5.0, Vec3(0.1, 0, 0));
  // Yaw 90 deg maps body x to world y.
  EXPECT_NEAR((tr[0].p_rx_in_world - gt[0].p_body_in_world - Vec3(0, 0.1, 0)).norm(), 0.0, 1e-12);
}

TEST(RadioGenerator, ChannelIsSpatiallyConsistentAndNormalised) {
  const auto sc = loadScenario(kScenarioDir, "3gpp_38901_indoor_los");
  MultipathChannel ch(sc.channel, sc.prs, Vec3(7, 13, 3), 2, 1);
  double ds1, k1, ds2, k2;
  ch.largeScaleAt(Vec3(0, 0, 1), ds1, k1);
  ch.largeScaleAt(Vec3(0.01, 0, 1), ds2, k2);
  // 1 cm against an 8 m decorrelation distance: the fields change by ~1e-3 of their std.
  EXPECT_NEAR(std::log10(ds1), std::log10(ds2), 0.01);
  EXPECT_NEAR(k1, k2, 0.05);
  // Average power of all taps over many positions is ~1 (LOS K/(K+1) + clusters 1/(K+1); small-scale fading).
  double sum = 0.0;
  const int n = 400;
  for (int i = 0; i < n; ++i) {
    const auto paths = ch.paths(Vec3(0.013 * i, 0.007 * i, 1.0), Vec3::Zero());
    for (const auto& p : paths) sum += std::norm(p.gain_per_symbol[0]);
  }
  EXPECT_NEAR(sum / n, 1.0, 0.1);  // cluster power fluctuates (sum of 20 sub-paths each); 10 % is > 4 sigma
}

TEST(RadioGenerator, NoMultipathLeavesOneUnitTap) {
  auto sc = loadScenario(kScenarioDir, "mmmagic_indoor_los");
  sc.channel.multipath = false;
  MultipathChannel ch(sc.channel, sc.prs, Vec3(-10, -7, 2), 1, 1);
  const auto paths = ch.paths(Vec3(1, 2, 1), Vec3(0.5, 0, 0));
  ASSERT_EQ(paths.size(), 1u);
  EXPECT_NEAR(paths[0].delay_s * kSpeedOfLight, (Vec3(1, 2, 1) - Vec3(-10, -7, 2)).norm(), 1e-9);
  EXPECT_NEAR(std::abs(paths[0].gain_per_symbol[0]), 1.0, 1e-12);
}
