// Per-epoch multilateration: exact fixes from noise-free ranges, failure (not a wrong answer) when under-determined,
// the stream form on a short synthetic flight, bad input counted like the graph estimator.
#include <gtest/gtest.h>

#include "toa_imu_localization/estimation/multilateration.h"
#include "toa_imu_localization/sim/synthetic.h"
#include "toa_imu_localization/eval/metrics.h"
#include "toa_imu_localization/experiment/offline_run.h"
#include "helpers/stations.h"
#include "toa_imu_localization/input/input_sequencer.h"

using namespace til;
using namespace til::baseline;

namespace {
std::map<int, Vec3> stationsMap(int k) {
  std::map<int, Vec3> m;
  for (const auto& b : til::testing::paperPositions(k)) m[b.id] = b.p_in_world;
  return m;
}
std::vector<RangeMeasurement> exactRanges(const Vec3& p, int k) {
  std::vector<RangeMeasurement> out;
  for (const auto& b : til::testing::paperPositions(k)) {
    RangeMeasurement r;
    r.bs_id = b.id;
    r.range_m = (p - b.p_in_world).norm();
    r.sigma_m = 0.18;
    out.push_back(r);
  }
  return out;
}
}  // namespace

TEST(Multilateration, ExactFromNoiseFreeRangesToFourStations) {
  MultilaterationParams p;
  p.tol_m = 1e-10;
  for (const Vec3& truth : {Vec3(1.0, -2.0, 1.5), Vec3(-3.0, 3.0, 0.5), Vec3(0.0, 0.0, 2.5)}) {
    const auto bs = stationsMap(4);
    // From the stations' centroid (the stream form's guess before any fix).
    Vec3 c = Vec3::Zero();
    for (const auto& kv : bs) c += kv.second / double(bs.size());
    const auto f = multilaterate(exactRanges(truth, 4), bs, c, p);
    ASSERT_TRUE(f.ok) << f.reason << " cond " << f.condition << " it " << f.iterations << " p " << f.p.transpose();
    EXPECT_LT((f.p - truth).norm(), 1e-6);
    EXPECT_LT(f.chi2, 1e-12);
    EXPECT_GT(f.condition, 1.0);
  }
}

TEST(Multilateration, ReportsFailureWithTwoOrThreeStations) {
  MultilaterationParams p;
  const Vec3 truth(1.0, -2.0, 1.5);
  auto f2 = multilaterate(exactRanges(truth, 2), stationsMap(2), Vec3::Zero(), p);
  EXPECT_FALSE(f2.ok);
  EXPECT_EQ(f2.reason, "too_few_stations");
  auto f3 = multilaterate(exactRanges(truth, 3), stationsMap(3), Vec3::Zero(), p);
  EXPECT_FALSE(f3.ok);
  // Even when allowed to try with 2 stations, the rank-deficient normal matrix is reported, not a position.
  p.min_stations = 2;
  f2 = multilaterate(exactRanges(truth, 2), stationsMap(2), Vec3::Zero(), p);
  EXPECT_FALSE(f2.ok);
  EXPECT_EQ(f2.reason, "ill_conditioned");
}

TEST(Multilateration, IllConditionedGeometryIsRejected) {
  // Four stations on a line: the position about that line is undetermined.
  std::map<int, Vec3> bs = {{1, {0, 0, 0}}, {2, {10, 0, 0}}, {3, {20, 0, 0}}, {4, {30, 0, 0}}};
  std::vector<RangeMeasurement> rs;
  const Vec3 truth(5, 3, 1);
  for (const auto& kv : bs) {
    RangeMeasurement r;
    r.bs_id = kv.first;
    r.range_m = (truth - kv.second).norm();
    r.sigma_m = 0.1;
    rs.push_back(r);
  }
  const auto f = multilaterate(rs, bs, Vec3(4, 2, 2), MultilaterationParams{});
  EXPECT_FALSE(f.ok);
  EXPECT_EQ(f.reason, "ill_conditioned");
}

TEST(Multilateration, StreamConvergesOnShortSyntheticFlight) {
  synthetic::FlightOptions fo;
  fo.duration_s = 20.0;
  const auto flight = synthetic::generateFlight(fo);
  pipeline::OfflineOptions opt;
  opt.stations = til::testing::paperStations();
  auto est = pipeline::makeStreamEstimator("multilateration", opt);
  const auto res = pipeline::runOfflineWith(flight.dataset, opt, pipeline::gaussianRangeSource(0.18, 1), *est);
  EXPECT_FALSE(est->hasOrientation());
  ASSERT_GT(res.trajectory.size(), 90u);  // ~5 Hz fixes
  const auto e = eval::positionErrors(eval::associate(res.trajectory, flight.dataset.groundtruth));
  EXPECT_LT(e.ate_rmse_m, 0.8);  // z is weakly determined by the paper's station heights
  EXPECT_LT(e.rmse_xyz_m.x(), 0.3);
}

TEST(Multilateration, BadInputIsCounted) {
  // Input checks are the sequencer's, with the filter's grid; a late range is the filter's own fault.
  MultilaterationParams p;
  p.input.base_stations = til::testing::paperPositions();
  MultilaterationEstimator est(p);
  pipeline::EpochSequencer grid(est.gridParams());
  NavState x0;
  x0.t_s = 1.0;
  ImuSample s;
  s.t_s = 1.0;
  s.acc_mps2 = Vec3(0, 0, kGravity);
  grid.addImu(s);
  est.initialize(x0);
  grid.start(x0.t_s);
  RangeMeasurement r;
  r.t_s = 1.2;
  r.bs_id = 9;
  r.range_m = 3.0;
  r.sigma_m = 0.1;
  EXPECT_FALSE(grid.addRange(r));
  r.bs_id = 1;
  r.range_m = std::nan("");
  EXPECT_FALSE(grid.addRange(r));
  r.range_m = -1.0;
  EXPECT_FALSE(grid.addRange(r));
  s.t_s = 0.9;
  grid.addImu(s);
  s.acc_mps2.x() = std::nan("");
  s.t_s = 1.5;
  grid.addImu(s);
  EXPECT_EQ(grid.rejected().count("range_unknown_bs"), 1u);
  EXPECT_EQ(grid.rejected().count("range_nonfinite"), 1u);
  EXPECT_EQ(grid.rejected().count("range_negative"), 1u);
  EXPECT_EQ(grid.rejected().count("imu_not_increasing"), 1u);
  EXPECT_EQ(grid.rejected().count("imu_nonfinite"), 1u);
  Epoch e;
  e.index = 3;
  e.t_s = 1.3;
  r.range_m = 3.0;
  e.late = {{0, r}, {2, r}};
  est.step(e);
  EXPECT_EQ(est.faults().count("range_too_late"), 1u);  // epoch 2 was processed; epoch 0 is the start
  EXPECT_EQ(est.diagnostics().at("ranges_at_start_unused"), 1.0);
}
