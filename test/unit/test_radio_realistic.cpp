// The realistic radio layer: TR 38.901 path loss and LOS probability, link budget and missed detections, ray
// casting through an environment, NLOS channels, clocks and measurement types, bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>

#include "toa_imu_localization/radio/propagation.h"
#include "toa_imu_localization/radio/toa_generator.h"
#include "helpers/stations.h"

using namespace til;
using namespace til::radio;

namespace {

const std::string kScenarioDir = std::string(TIL_SOURCE_DIR) + "/config/scenarios";
const std::string kEnvDir = std::string(TIL_SOURCE_DIR) + "/config/environments";

std::string errorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

std::string writeTemp(const std::string& name, const std::string& text) {
  const std::string p = std::string(TIL_BINARY_DIR) + "/" + name;
  std::ofstream(p) << text;
  return p;
}

ToaGeneratorConfig config(const std::string& scenario, std::uint64_t seed = 1) {
  ToaGeneratorConfig c;
  c.scenario = loadScenario(kScenarioDir, scenario);
  c.mode = DetectionMode::kRefined;
  c.seed = seed;
  c.base_stations = til::testing::paperStations();
  return c;
}

}  // namespace

// TR 38.901 V16.1.0 Table 7.4.1-1, written out here independently of propagation.cpp (constants of the table:
// PL = A + B log10(d3D / 1 m) + C log10(fc / 1 GHz); NLOS = max with the LOS value, InF-DL also with InF-SL).
TEST(RadioPropagation, PathLossEqualsTheTableFormulasOnAGrid) {
  struct Row { PropagationModel m; double a, b, c; };
  const Row los_inh{PropagationModel::kInhOffice, 32.4, 17.3, 20.0};
  const Row los_inf{PropagationModel::kInfSl, 31.84, 21.50, 19.00};
  const Row nlos[] = {{PropagationModel::kInhOffice, 17.30, 38.3, 24.9}, {PropagationModel::kInfSl, 33.0, 25.5, 20.0},
                      {PropagationModel::kInfDl, 18.6, 35.7, 20.0},      {PropagationModel::kInfSh, 32.4, 23.0, 20.0},
                      {PropagationModel::kInfDh, 33.63, 21.9, 20.0}};
  auto pl = [](const Row& r, double d, double f) { return r.a + r.b * std::log10(d) + r.c * std::log10(f); };
  int checked = 0;
  for (double f : {0.7, 3.5, 5.0, 28.0, 60.0, 78.0})
    for (double d = 1.0; d <= 150.0; d *= 1.37) {
      // 0.01 dB: the requirement; the formulas are evaluated in double, so equality is far tighter.
      EXPECT_NEAR(pathLossLosDb(PropagationModel::kInhOffice, d, f), pl(los_inh, d, f), 0.01);
      for (auto m : {PropagationModel::kInfSl, PropagationModel::kInfDl, PropagationModel::kInfSh, PropagationModel::kInfDh})
        EXPECT_NEAR(pathLossLosDb(m, d, f), pl(los_inf, d, f), 0.01);
      for (const Row& r : nlos) {
        const double los = r.m == PropagationModel::kInhOffice ? pl(los_inh, d, f) : pl(los_inf, d, f);
        double ref = std::max(los, pl(r, d, f));
        if (r.m == PropagationModel::kInfDl) ref = std::max(ref, pl(nlos[1], d, f));
        EXPECT_NEAR(pathLossNlosDb(r.m, d, f), ref, 0.01) << toString(r.m) << " d=" << d << " f=" << f;
        ++checked;
      }
    }
  EXPECT_GT(checked, 300);
  // The NLOS branch is really used somewhere (InH at 10 m, 28 GHz: 17.3 + 38.3 + 36.0 = 91.6 > 32.4 + 17.3 + 28.9).
  EXPECT_GT(pathLossNlosDb(PropagationModel::kInhOffice, 10.0, 28.0), pathLossLosDb(PropagationModel::kInhOffice, 10.0, 28.0) + 10.0);
  EXPECT_DOUBLE_EQ(shadowFadingStdDb(PropagationModel::kInhOffice, false), 8.03);
  EXPECT_DOUBLE_EQ(shadowFadingStdDb(PropagationModel::kInfDh, false), 4.0);
  // -174 dBm/Hz + 10 log10(120 kHz) + 9 dB = -114.21 dBm.
  EXPECT_NEAR(noisePerReDbm(120e3, 9.0), -114.208, 1e-3);
}

// The statistical LOS state: over many independent links the LOS fraction equals Table 7.4.2-1's probability.
TEST(RadioPropagation, EmpiricalLosProbabilityMatchesTheFormula) {
  // Reference formulas, written out from Table 7.4.2-1.
  auto inh = [](double d) {
    return d <= 1.2 ? 1.0 : d < 6.5 ? std::exp(-(d - 1.2) / 4.7) : 0.32 * std::exp(-(d - 6.5) / 32.6);
  };
  InfClutter cl;  // r = 0.4, d_clutter = 2 m, h_c = 6 m
  auto inf_dh = [&](double d, double hbs, double hut) {
    const double k = -cl.size_m / std::log(1.0 - cl.density) * (hbs - hut) / (cl.height_m - hut);
    return std::exp(-d / k);
  };
  ToaGeneratorConfig c = config("inh_mixed_office_400mhz");
  c.scenario.los_mode = LosMode::kStatistical;
  c.scenario.link_budget.enabled = false;
  c.base_stations.resize(1);
  c.base_stations[0].bs.p_in_world = Vec3(0.0, 0.0, 3.0);
  const int kSeeds = 8000;  // binomial std <= 0.56 %: the 2 % bound is 3.6 sigma per grid point
  for (PropagationModel m : {PropagationModel::kInhOffice, PropagationModel::kInfDh}) {
    c.scenario.propagation = m;
    c.scenario.clutter = cl;
    c.base_stations[0].bs.p_in_world.z() = m == PropagationModel::kInfDh ? 8.0 : 3.0;
    std::vector<std::unique_ptr<ToaGenerator>> gens;
    for (int s = 0; s < kSeeds; ++s) {
      c.seed = 1000 + s;
      gens.push_back(std::make_unique<ToaGenerator>(c));
    }
    for (double d : {0.8, 2.0, 4.0, 6.0, 8.0, 12.0, 20.0, 35.0}) {
      const Vec3 p(d, 0.0, 1.5);
      int los = 0;
      for (auto& g : gens) los += g->losState(0, p) ? 1 : 0;
      const double ref = m == PropagationModel::kInhOffice ? inh(d) : inf_dh(d, 8.0, 1.5);
      EXPECT_NEAR(static_cast<double>(los) / kSeeds, ref, 0.02) << toString(m) << " d = " << d;
    }
  }
}

TEST(RadioPropagation, LosStateIsSpatiallyConsistent) {
  ToaGeneratorConfig c = config("inh_mixed_office_400mhz");
  c.scenario.los_mode = LosMode::kStatistical;
  ToaGenerator g(c);
  // Along a 40 m line at 0.05 m steps, the state changes at most a few times per correlation distance (10 m),
  // unlike an i.i.d. draw per epoch, which at P ~ 0.3 would change ~40 % of the steps (320 times).
  int changes = 0;
  bool prev = g.losState(3, Vec3(-20, 0, 1.5));
  for (int i = 1; i <= 800; ++i) {
    const bool s = g.losState(3, Vec3(-20 + 0.05 * i, 0, 1.5));
    changes += s != prev;
    prev = s;
  }
  EXPECT_LT(changes, 40);
}

TEST(RadioGeometry, RayCastingThroughBoxesAndPolygons) {
  Obstacle box;
  box.name = "box";
  box.polygon = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  box.z_min_m = 0.0, box.z_max_m = 2.0;
  EXPECT_TRUE(box.blocks(Vec3(-1, 0.5, 1), Vec3(2, 0.5, 1)));     // straight through
  EXPECT_FALSE(box.blocks(Vec3(-1, 1.5, 1), Vec3(2, 1.5, 1)));    // beside it
  EXPECT_FALSE(box.blocks(Vec3(-1, 0.5, 2.5), Vec3(2, 0.5, 2.5)));  // above it
  EXPECT_TRUE(box.blocks(Vec3(-1, 0.5, 3.0), Vec3(2, 0.5, 0.5)));  // descending into it
  EXPECT_FALSE(box.blocks(Vec3(-1, 0.5, 1), Vec3(-0.1, 0.5, 1)));  // ends before it
  EXPECT_TRUE(box.contains(Vec3(0.5, 0.5, 1.0)));
  Obstacle tri;
  tri.polygon = {{0, 0}, {4, 0}, {0, 4}};  // a triangle: the bounding box would block more
  tri.z_min_m = 0, tri.z_max_m = 3;
  EXPECT_FALSE(tri.blocks(Vec3(3.5, 5, 1), Vec3(5, 3.5, 1)));
  EXPECT_TRUE(tri.blocks(Vec3(1, 5, 1), Vec3(1, -1, 1)));
}

TEST(RadioGeometry, ShippedEnvironmentsBlockSomeLinksForPartOfTheFlight) {
  for (const char* sc : {"inh_mixed_office_400mhz", "inf_dh_400mhz"}) {
    ToaGenerator g(config(sc));
    // A sweep over the flight area of V1_01 (x -2.3..2.1, y -2.5..3.3, z 1.3).
    int partial = 0;
    for (size_t b = 0; b < 5; ++b) {
      int los = 0, n = 0;
      for (double x = -2.2; x <= 2.0; x += 0.2)
        for (double y = -2.4; y <= 3.2; y += 0.2, ++n) los += g.losState(b, Vec3(x, y, 1.3)) ? 1 : 0;
      if (los > 0 && los < n) ++partial;
    }
    EXPECT_GE(partial, 3) << sc << ": at least 3 BSs are LOS in part of the area and NLOS in another";
  }
}

TEST(RadioGeometry, NlosLinksAreLateAndLosLinksAreNot) {
  // InH at 400 MHz over a 40 s synthetic circle: the first detected path of a blocked link is late on average
  // (the §7.6.9 delay plus cluster spread), a LOS link is unbiased to within a few centimetres.
  ToaGeneratorConfig c = config("inh_mixed_office_400mhz");
  c.scenario.link_budget.enabled = false;  // fixed 10 dB: no missed detections, a clean comparison
  ToaGenerator g(c);
  double los_sum = 0, nlos_sum = 0, nlos_first = 0;
  int nl = 0, nn = 0;
  for (int k = 0; k < 200; ++k) {
    const double a = 0.05 * k;
    const Vec3 p(1.8 * std::cos(a), 0.4 + 2.5 * std::sin(a), 1.3);
    for (const auto& r : g.generateReports(100.0 + 0.2 * k, p, Vec3::Zero())) {
      if (!r.meas.detected) continue;
      const double e = r.meas.range_m - r.meas.true_range_m;
      if (r.los) los_sum += e, ++nl;
      else nlos_sum += e, nlos_first += r.first_path_excess_m, ++nn;
    }
  }
  ASSERT_GT(nl, 100);
  ASSERT_GT(nn, 100);
  EXPECT_LT(std::abs(los_sum / nl), 0.05);  // refined LOS bias at 400 MHz is millimetres (docs/radio.md)
  EXPECT_GT(nlos_sum / nn, 0.3);            // the 2.5 ns median extra delay alone is 0.75 m
  // The true first-path excess delay: 0 when an attenuated direct path is left, the extra delay otherwise (the
  // column of 70 dB removes it for BS4), so its mean over NLOS links is positive, and below the detected error.
  EXPECT_GT(nlos_first / nn, 0.05);
  EXPECT_LT(nlos_first / nn, nlos_sum / nn);
}

TEST(RadioLinkBudget, SnrFollowsTheBudgetAndWeakLinksAreNotDetected) {
  ToaGeneratorConfig c = config("inh_mixed_office_400mhz");
  c.scenario.los_mode = LosMode::kAlways;
  c.scenario.link_budget.shadow_fading = false;
  c.scenario.channel.multipath = false;  // one unit tap: the measured path SNR is the budget's
  c.base_stations.resize(1);
  c.base_stations[0].bs.p_in_world = Vec3(0, 0, 1.5);
  ToaGenerator g(c);
  const double d = 20.0;
  const auto r = g.generateOne(0, 10.0, Vec3(d, 0, 1.5), Vec3::Zero());
  // 23 dBm - 10 log10(3300) + 0 + 0 - (32.4 + 17.3 log10 20 + 20 log10 78) - (-174 + 10 log10(120e3) + 9)
  const double ref = 23.0 - 10 * std::log10(3300.0) - (32.4 + 17.3 * std::log10(d) + 20 * std::log10(78.0)) -
                     (-174.0 + 10 * std::log10(120e3) + 9.0);
  EXPECT_NEAR(r.snr_db, ref, 1e-9);
  EXPECT_TRUE(r.meas.detected);
  // The measured SNR of the detected path agrees with the budget (0.5 dB: the noise-floor estimate from 1536
  // profile samples has a std of 2.5 %, ~0.1 dB, and the noise adds to the peak by ~1/sqrt(SNR_total)).
  EXPECT_NEAR(r.path_snr_db, ref, 0.5);
  // 1 mW over the carrier, 60 dB less antenna gain: far below the 13 dB detection threshold: never a made-up range.
  c.scenario.link_budget.tx_power_dbm = 0.0;
  c.scenario.link_budget.ue_antenna_gain_dbi = -40.0;
  ToaGenerator weak(c);
  int missed = 0;
  for (int k = 0; k < 20; ++k) {
    const auto w = weak.generateOne(0, 10.0 + 0.2 * k, Vec3(d, 0, 1.5), Vec3::Zero());
    if (!w.meas.detected) {
      ++missed;
      EXPECT_TRUE(std::isnan(w.meas.range_m));
    }
  }
  EXPECT_EQ(missed, 20);
  // Per-BS transmit power from the deployment overrides the scenario's.
  c.base_stations[0].tx_power_dbm = 33.0;
  ToaGenerator strong(c);
  EXPECT_NEAR(strong.generateOne(0, 10.0, Vec3(d, 0, 1.5), Vec3::Zero()).snr_db, ref + 10.0 - 40.0, 1e-9);
}

TEST(RadioClocks, TdoaWithIdealClocksIsTheDifferenceOfToas) {
  ToaGeneratorConfig c = config("inh_mixed_office_400mhz");
  c.scenario.los_mode = LosMode::kAlways;
  ToaGenerator toa(c);
  c.scenario.measurement_type = MeasurementType::kTdoa;
  c.scenario.tdoa_reference_bs = 5;
  ToaGenerator tdoa(c);
  for (int k = 0; k < 20; ++k) {
    const Vec3 p(0.3 * k - 2.0, 0.5, 1.2);
    const auto a = toa.generateReports(50.0 + 0.2 * k, p, Vec3::Zero());
    const auto b = tdoa.generateReports(50.0 + 0.2 * k, p, Vec3::Zero());
    ASSERT_EQ(b.size(), 4u);
    for (const auto& r : b) {
      EXPECT_EQ(r.meas.type, MeasurementType::kTdoa);
      EXPECT_EQ(r.meas.ref_bs_id, 5);
      const auto& ai = a[r.meas.bs_id - 1].meas;
      const auto& aref = a[4].meas;
      // 1e-9 m: both are the same detections, the difference is one subtraction.
      EXPECT_NEAR(r.meas.range_m, ai.range_m - aref.range_m, 1e-9);
      EXPECT_NEAR(r.meas.true_range_m, ai.true_range_m - aref.true_range_m, 1e-9);
    }
  }
}

TEST(RadioClocks, ClockErrorStatisticsMatchTheConfiguration) {
  ToaGeneratorConfig c = config("inh_mixed_office_400mhz");
  c.scenario.los_mode = LosMode::kAlways;
  c.scenario.link_budget.enabled = false;
  ToaGenerator ideal(c);
  c.scenario.measurement_type = MeasurementType::kPseudorange;
  c.scenario.clocks.rx_offset_ns = 30.0;
  c.scenario.clocks.rx_drift_ppb = 50.0;  // 50 ns/s: +5 ns over the 100 s below
  c.scenario.clocks.bs_jitter_ns = 0.5;
  c.base_stations[1].clock_offset_ns = -4.0;
  ToaGenerator clk(c);
  const double cns = kSpeedOfLight * 1e-9;
  double s1 = 0, s2 = 0, bias_bs2 = 0;
  int n = 0;
  for (int k = 0; k < 500; ++k) {
    const double t = 10.0 + 0.2 * k;
    const Vec3 p(std::cos(0.1 * k), std::sin(0.1 * k), 1.2);
    const auto a = ideal.generateReports(t, p, Vec3::Zero());
    const auto b = clk.generateReports(t, p, Vec3::Zero());
    const double rx = 30.0 + 50.0 * (t - 10.0);  // ns; no random walk configured
    for (size_t i = 0; i < a.size(); ++i) {
      EXPECT_EQ(b[i].meas.type, MeasurementType::kPseudorange);
      EXPECT_NEAR(b[i].rx_clock_offset_ns, rx, 1e-6);
      const double d = (b[i].meas.range_m - a[i].meas.range_m) / cns - rx;  // = -(BS offset + jitter) [ns]
      if (i == 1) bias_bs2 += d;
      else s1 += d, s2 += d * d, ++n;
    }
  }
  const double mean = s1 / n, sd = std::sqrt(s2 / n - mean * mean);
  // Jitter 0.5 ns: the mean of 2000 draws is within 4 std errors (0.045 ns), the std within 10 %.
  EXPECT_NEAR(mean, 0.0, 0.045);
  EXPECT_NEAR(sd, 0.5, 0.05);
  EXPECT_NEAR(bias_bs2 / 500, 4.0, 0.09);  // deployment clock_offset_ns = -4: the range gets +4 ns
  // The receiver clock cancels in TDOA; the BS constant remains (per-BS synchronisation error).
  c.scenario.measurement_type = MeasurementType::kTdoa;
  c.scenario.clocks.bs_jitter_ns = 0.0;
  ToaGenerator td(c);
  c.scenario.clocks = ClockConfig();
  c.base_stations[1].clock_offset_ns.reset();
  ToaGenerator td0(c);
  const auto x = td.generateReports(20.0, Vec3(0.5, 0.5, 1.2), Vec3::Zero());
  const auto y = td0.generateReports(20.0, Vec3(0.5, 0.5, 1.2), Vec3::Zero());
  EXPECT_NEAR((x[0].meas.range_m - y[0].meas.range_m) / cns, 4.0, 1e-6);  // BS2 - BS1: +4 ns
  EXPECT_NEAR((x[1].meas.range_m - y[1].meas.range_m) / cns, 0.0, 1e-6);
}

TEST(RadioClocks, RttCancelsTheReceiverClock) {
  ToaGeneratorConfig c = config("inh_mixed_office_400mhz");
  c.scenario.los_mode = LosMode::kAlways;
  c.scenario.link_budget.enabled = false;
  c.scenario.measurement_type = MeasurementType::kRtt;
  c.scenario.clocks.rx_offset_ns = 1000.0;  // 300 m of receiver clock error: gone in a round trip
  c.base_stations[0].clock_offset_ns = 100.0;
  ToaGenerator g(c);
  double s = 0;
  int n = 0;
  for (int k = 0; k < 50; ++k)
    for (const auto& r : g.generateReports(10.0 + 0.2 * k, Vec3(0.1 * k - 2, 0, 1.2), Vec3::Zero())) {
      EXPECT_EQ(r.meas.type, MeasurementType::kRtt);
      if (r.meas.detected) s += std::abs(r.meas.range_m - r.meas.true_range_m), ++n;
    }
  EXPECT_LT(s / n, 0.1);  // LOS refined at 400 MHz: centimetres, nothing of the 300 m / 30 m clock offsets
}

TEST(RadioBadInput, EnvironmentAndScenarioErrorsNameFileEntryAndValue) {
  const std::string env_unknown = writeTemp("env_unknown.yaml",
      "name: x\nobstacles:\n  - {name: a, box_min_m: [0, 0, 0], box_max_m: [1, 1, 1], colour: red}\n");
  std::string e = errorOf([&] { loadEnvironmentFile(env_unknown); });
  EXPECT_NE(e.find("env_unknown.yaml:3"), std::string::npos) << e;
  EXPECT_NE(e.find("colour"), std::string::npos) << e;
  const std::string env_degenerate = writeTemp("env_degenerate.yaml",
      "name: x\nobstacles:\n  - {name: flat, polygon_m: [[0, 0], [1, 1], [2, 2]], z_range_m: [0, 1]}\n"
      "  - {name: bowtie, polygon_m: [[0, 0], [2, 2], [2, 0], [0, 1]], z_range_m: [0, 1]}\n"
      "  - {name: thin, box_min_m: [0, 0, 0], box_max_m: [1, 0, 1]}\n");
  e = errorOf([&] { loadEnvironmentFile(env_degenerate); });
  EXPECT_NE(e.find("(flat)"), std::string::npos) << e;
  EXPECT_NE(e.find("degenerate polygon"), std::string::npos) << e;
  EXPECT_NE(e.find("(bowtie)"), std::string::npos) << e;
  EXPECT_NE(e.find("self-intersecting"), std::string::npos) << e;
  EXPECT_NE(e.find("(thin)"), std::string::npos) << e;
  // A BS inside an obstacle: the file, obstacle, BS and position.
  ToaGeneratorConfig c = config("inh_mixed_office_400mhz");
  c.base_stations[0].bs.p_in_world = Vec3(-4.3, -3.0, 1.0);  // inside equipment_rack_west
  e = errorOf([&] { ToaGenerator g(c); });
  EXPECT_NE(e.find("vicon_room_v1_01.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("equipment_rack_west"), std::string::npos) << e;
  EXPECT_NE(e.find("BS1"), std::string::npos) << e;
  // Scenario: unknown key, negative power, noise figure out of range.
  std::ifstream in(kScenarioDir + "/inh_mixed_office_400mhz.yaml");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto replace = [](std::string s, const std::string& a, const std::string& b) { return s.replace(s.find(a), a.size(), b); };
  std::string bad = replace(text, "tx_power_dbm: 23.0", "tx_power_dbm: -5.0");
  bad = replace(bad, "noise_figure_db: 9.0", "noise_figure_db: 45.0");
  bad = replace(bad, "environment: ../environments/", "environment: " + kEnvDir + "/");
  bad += "antenna_tilt_deg: 3\n";
  const std::string sp = writeTemp("bad_scenario.yaml", bad);
  e = errorOf([&] { loadScenarioFile(sp); });
  EXPECT_NE(e.find("bad_scenario.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("tx_power_dbm = -5"), std::string::npos) << e;
  EXPECT_NE(e.find("noise_figure_db = 45"), std::string::npos) << e;
  EXPECT_NE(e.find("antenna_tilt_deg"), std::string::npos) << e;
  // A per-BS negative power in the deployment file.
  const std::string dep = writeTemp("bad_dep.yaml", "base_stations:\n  - {id: 1, position_m: [0, 0, 3], prs_id: 1, comb_offset: 0, tx_power_dbm: -3}\n");
  e = errorOf([&] { loadDeployment(dep); });
  EXPECT_NE(e.find("tx_power_dbm = -3"), std::string::npos) << e;
  EXPECT_NE(e.find("bad_dep.yaml"), std::string::npos) << e;
}

TEST(RadioScenarios, NewScenarioFilesLoadAtThePapersThreeNumerologies) {
  for (const char* base : {"inh_mixed_office_", "inf_dh_"}) {
    const double scs[] = {30, 60, 120}, fc[] = {5, 28, 78};
    const char* bw[] = {"100mhz", "200mhz", "400mhz"};
    for (int i = 0; i < 3; ++i) {
      const auto s = loadScenario(kScenarioDir, std::string(base) + bw[i]);
      EXPECT_DOUBLE_EQ(s.prs.scs_khz, scs[i]);
      EXPECT_DOUBLE_EQ(s.channel.carrier_ghz, fc[i]);
      EXPECT_TRUE(s.link_budget.enabled);
      EXPECT_EQ(s.los_mode, LosMode::kGeometry);
      EXPECT_FALSE(s.environment.obstacles.empty());
      EXPECT_TRUE(s.nlos_channel.nlos);
    }
  }
  // The paper's scenarios keep every new model off.
  for (const char* paper : {"quadriga_industrial_los", "3gpp_38901_indoor_los", "mmmagic_indoor_los"})
    EXPECT_FALSE(loadScenario(kScenarioDir, paper).realistic()) << paper;
}
