// The paper's three LOS scenarios are pinned bit for bit: the ranges generated over V1_01 for fixed seeds (an
// FNV-1a hash of every output bit) and the Table II per-BS error mean / std. Recorded before the link budget,
// LOS/NLOS, geometry and clock models were added; every new model is off in these scenario files, so these
// figures must never change.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <string>

#include "toa_imu_localization/io/dataset_io.h"
#include "toa_imu_localization/radio/toa_generator.h"
#include "helpers/stations.h"

using namespace til;
using namespace til::radio;

namespace {

struct Pin {
  const char* scenario;
  DetectionMode mode;
  std::uint64_t seed;
  std::uint64_t hash;   // FNV-1a over (t, bs, range, sigma, quality, detected) of every measurement
  double std_m[5];      // per-BS std of range - true range (Table II layout), 4 decimals
};

// Recorded with the generator of commit ba09b9a (before the link-budget / NLOS / clock models).
const Pin kPins[] = {
    {"quadriga_industrial_los", DetectionMode::kPaper, 1, 0x912e3253b8d2f794ull, {1.0817, 0.8315, 1.0875, 1.8270, 1.8181}},
    {"quadriga_industrial_los", DetectionMode::kRefined, 2, 0x6e552c85f6cb80bdull, {0.7907, 0.2354, 0.4777, 0.3471, 0.0748}},
    {"3gpp_38901_indoor_los", DetectionMode::kPaper, 1, 0xdeb938ee8384b6c9ull, {0.3456, 0.3479, 0.3342, 0.3994, 0.3862}},
    {"3gpp_38901_indoor_los", DetectionMode::kRefined, 2, 0xc34c59a8f1244b4dull, {0.0143, 0.0070, 0.0343, 0.0246, 0.1396}},
    {"mmmagic_indoor_los", DetectionMode::kPaper, 1, 0x2328f3a6d4054dd1ull, {0.1856, 0.1776, 0.1805, 0.1633, 0.1736}},
    {"mmmagic_indoor_los", DetectionMode::kRefined, 2, 0xbe0c07588e5d14e2ull, {0.0048, 0.0016, 0.0017, 0.0016, 0.0491}},
};

std::uint64_t fnv(std::uint64_t h, const void* p, size_t n) {
  const auto* b = static_cast<const unsigned char*>(p);
  for (size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 0x100000001B3ull;
  return h;
}

}  // namespace

TEST(RadioPaperPins, PaperScenariosAreBitIdenticalToTheRecordedRuns) {
  const Trajectory gt = loadGroundTruth(TIL_EUROC_DIR);
  for (const Pin& pin : kPins) {
    ToaGeneratorConfig cfg;
    cfg.scenario = loadScenario(std::string(TIL_SOURCE_DIR) + "/config/scenarios", pin.scenario);
    cfg.mode = pin.mode;
    cfg.seed = pin.seed;
    cfg.base_stations = til::testing::paperStations();
    ToaGenerator gen(cfg);
    const auto ms = gen.generateSeries(gt);
    std::uint64_t h = 0xCBF29CE484222325ull;
    std::map<int, std::pair<double, double>> acc;
    std::map<int, int> n;
    for (const auto& m : ms) {
      h = fnv(h, &m.t_s, sizeof m.t_s);
      h = fnv(h, &m.bs_id, sizeof m.bs_id);
      h = fnv(h, &m.range_m, sizeof m.range_m);
      h = fnv(h, &m.sigma_m, sizeof m.sigma_m);
      h = fnv(h, &m.quality, sizeof m.quality);
      const unsigned char det = m.detected ? 1 : 0;
      h = fnv(h, &det, 1);
      if (m.detected) {
        const double e = m.range_m - m.true_range_m;
        acc[m.bs_id].first += e, acc[m.bs_id].second += e * e, ++n[m.bs_id];
      }
    }
    char line[256];
    std::string got;
    for (int id = 1; id <= 5; ++id) {
      const double mean = acc[id].first / n[id];
      const double sd = std::sqrt((acc[id].second - n[id] * mean * mean) / (n[id] - 1));
      std::snprintf(line, sizeof line, "%.4f%s", sd, id < 5 ? ", " : "");
      got += line;
      // 5e-5: the pins are printed to 4 decimals.
      EXPECT_NEAR(sd, pin.std_m[id - 1], 5e-5) << pin.scenario << " " << toString(pin.mode) << " BS" << id;
    }
    std::snprintf(line, sizeof line, "0x%016llxull", static_cast<unsigned long long>(h));
    EXPECT_EQ(h, pin.hash) << pin.scenario << " " << toString(pin.mode) << " seed " << pin.seed << ": got {"
                           << line << ", {" << got << "}} over " << ms.size() << " ranges";
  }
}
