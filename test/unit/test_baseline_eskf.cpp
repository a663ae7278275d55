// ESKF: convergence on a short synthetic flight, agreement with dead reckoning when ranges carry no weight, bad input.
#include <gtest/gtest.h>

#include "toa_imu_localization/baseline/eskf.h"
#include "toa_imu_localization/common/synthetic.h"
#include "toa_imu_localization/eval/metrics.h"
#include "toa_imu_localization/pipeline/stream_estimators.h"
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
