// ESKF: convergence on a short synthetic flight, agreement with dead reckoning when ranges carry no weight, bad input.
#include <gtest/gtest.h>

#include "toa_imu_localization/estimation/eskf.h"
#include "toa_imu_localization/sim/synthetic.h"
#include "toa_imu_localization/eval/metrics.h"
#include "toa_imu_localization/experiment/offline_run.h"
#include "helpers/stations.h"

using namespace til;

namespace {
const synthetic::SyntheticFlight& flight20() {
  static const synthetic::SyntheticFlight f = [] {
    synthetic::FlightOptions fo;
    fo.duration_s = 20.0;
    return synthetic::generateFlight(fo);
  }();
  return f;
}
double ate(const pipeline::StreamRunResult& r) {
  return eval::positionErrors(eval::associate(r.trajectory, flight20().dataset.groundtruth)).ate_rmse_m;
}
}  // namespace

TEST(Eskf, ConvergesOnShortSyntheticFlight) {
  pipeline::OfflineOptions opt;
  opt.stations = til::testing::paperStations();
  auto est = pipeline::makeStreamEstimator("eskf", opt);
  const auto res = pipeline::runOfflineWith(flight20().dataset, opt, pipeline::gaussianRangeSource(0.18, 1), *est);
  EXPECT_EQ(res.trajectory.size(), 201u);  // x0 + 10 Hz epochs
  EXPECT_LT(ate(res), 0.25);
  EXPECT_TRUE(res.rejected.empty());  // input rejections and filter faults
}

TEST(Eskf, RangesImproveOnDeadReckoning) {
  pipeline::OfflineOptions opt;
  opt.stations = til::testing::paperStations();
  auto dr = pipeline::makeStreamEstimator("eskf", opt, {{"range_sigma_scale", "1e6"}});
  auto kf = pipeline::makeStreamEstimator("eskf", opt);
  const auto a = pipeline::runOfflineWith(flight20().dataset, opt, pipeline::gaussianRangeSource(0.18, 1), *dr);
  const auto b = pipeline::runOfflineWith(flight20().dataset, opt, pipeline::gaussianRangeSource(0.18, 1), *kf);
  EXPECT_GT(ate(a), 3.0 * ate(b));
}

TEST(Eskf, BadInputIsCountedAndSurvived) {
  pipeline::OfflineOptions opt;
  opt.stations = til::testing::paperStations();
  Dataset d = flight20().dataset;
  // IMU disorder, a duplicate, a NaN sample and a 0.3 s gap.
  std::swap(d.imu[400], d.imu[401]);
  d.imu.insert(d.imu.begin() + 800, d.imu[800]);
  d.imu[1200].gyro_radps.x() = std::nan("");
  d.imu.erase(d.imu.begin() + 2000, d.imu.begin() + 2060);
  auto est = pipeline::makeStreamEstimator("eskf", opt);
  auto src = pipeline::gaussianRangeSource(0.18, 1);
  pipeline::RangeSource bad = [&](const Trajectory& gt, const std::vector<double>& ep, const std::vector<StationConfig>& bs) {
    auto r = src(gt, ep, bs);
    r[20].bs_id = 42;
    r[30].range_m = std::nan("");
    r[40].range_m = -2.0;
    return r;
  };
  const auto res = pipeline::runOfflineWith(d, opt, bad, *est);
  EXPECT_EQ(res.rejected.at("imu_not_increasing"), 2u);
  EXPECT_EQ(res.rejected.at("imu_nonfinite"), 1u);
  EXPECT_EQ(res.rejected.at("imu_gap"), 1u);
  EXPECT_EQ(res.rejected.at("range_unknown_bs"), 1u);
  EXPECT_EQ(res.rejected.at("range_nonfinite"), 1u);
  EXPECT_EQ(res.rejected.at("range_negative"), 1u);
  EXPECT_LT(ate(res), 0.35);
}

TEST(Eskf, TdoaUpdatesAgainstAReferenceStation) {
  // Gaussian ranges turned into differences against BS 1 (types.h: tdoa = d_bs - d_ref); the filter uses them
  // through its TDOA update, the others refuse them (test_measurement_models.cpp).
  pipeline::OfflineOptions opt;
  opt.stations = til::testing::paperStations();
  const auto toa = pipeline::gaussianRangeSource(0.18, 1);
  const pipeline::RangeSource tdoa = [&toa](const Trajectory& gt, const std::vector<double>& epochs,
                                            const std::vector<StationConfig>& bss) {
    std::vector<RangeMeasurement> out;
    const auto rs = toa(gt, epochs, bss);
    for (size_t i = 0; i < rs.size(); ++i) {
      if (rs[i].bs_id != 1) continue;
      for (size_t j = i + 1; j < rs.size() && rs[j].t_s == rs[i].t_s; ++j) {
        RangeMeasurement d = rs[j];
        d.type = MeasurementType::kTdoa;
        d.ref_bs_id = 1;
        d.range_m = rs[j].range_m - rs[i].range_m;
        d.sigma_m = std::sqrt(2.0) * rs[j].sigma_m;
        out.push_back(d);
      }
    }
    return out;
  };
  auto kf = pipeline::makeStreamEstimator("eskf", opt);
  auto dr = pipeline::makeStreamEstimator("eskf", opt, {{"range_sigma_scale", "1e6"}});
  const auto a = pipeline::runOfflineWith(flight20().dataset, opt, tdoa, *kf);
  const auto b = pipeline::runOfflineWith(flight20().dataset, opt, tdoa, *dr);
  EXPECT_TRUE(a.rejected.empty());
  EXPECT_GT(a.ranges.size(), 4u * 100u - 8u);  // 4 differences per 5 Hz epoch over 20 s
  EXPECT_LT(ate(a), 0.4);  // TOA: < 0.25 (above); a difference carries sqrt(2) sigma: 0.25 x 1.4 + margin
  EXPECT_GT(ate(b), 3.0 * ate(a));
  std::printf("ESKF ATE with TDOA %.3f m, dead reckoning %.3f m\n", ate(a), ate(b));
}
