// rostest node for toa_generator_node: a Vicon marker stream (TransformStamped, as in the official EuRoC bag) in;
// /toa and /toa_truth out on the 5 Hz grid from the first pose, equal to what the signal layer computes offline
// (pipeline::toaRangeSource) from the body ground truth.
#include <geometry_msgs/TransformStamped.h>
#include <gtest/gtest.h>
#include <ros/ros.h>

#include <cmath>
#include <mutex>

#include "toa_imu_localization/ToaRangeArray.h"
#include "toa_imu_localization/sim/synthetic.h"
#include "toa_imu_localization/input/ground_truth_buffer.h"
#include "toa_imu_localization/experiment/offline_run.h"
#include "toa_imu_localization/ros/conversions.h"
#include "toa_imu_localization/ros/ground_truth_input.h"
#include "helpers/stations.h"

using namespace til;

namespace {
std::mutex mu;
std::vector<toa_imu_localization::ToaRangeArray> toas, truths;
}  // namespace

TEST(ToaGeneratorInterface, RangesMatchTheSignalLayer) {
  ros::NodeHandle nh;
  auto gt = nh.advertise<geometry_msgs::TransformStamped>("/vicon/firefly_sbx/firefly_sbx", 1000);
  auto s1 = nh.subscribe<toa_imu_localization::ToaRangeArray>("/toa", 100, [&](const toa_imu_localization::ToaRangeArrayConstPtr& m) {
    std::lock_guard<std::mutex> l(mu);
    toas.push_back(*m);
  });
  auto s2 = nh.subscribe<toa_imu_localization::ToaRangeArray>("/toa_truth", 100, [&](const toa_imu_localization::ToaRangeArrayConstPtr& m) {
    std::lock_guard<std::mutex> l(mu);
    truths.push_back(*m);
  });
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(20.0);
  while ((gt.getNumSubscribers() == 0 || s1.getNumPublishers() == 0 || s2.getNumPublishers() == 0) &&
         ros::WallTime::now() < deadline)
    ros::WallDuration(0.05).sleep();
  ASSERT_GT(gt.getNumSubscribers(), 0u);

  synthetic::FlightOptions fo;
  fo.duration_s = 3.0;
  const auto flight = synthetic::generateFlight(fo);
  const auto& body = flight.dataset.groundtruth;
  const Pose3 T_BS = *pipeline::poseFromRowMajor4x4(ros_layer::eurocViconTBS());
  ros::Rate rate(1000.0);
  for (const auto& b : body) {
    gt.publish(ros_layer::toTransformMsg(pipeline::markerFromBody(b, T_BS), "world", "vicon/firefly_sbx/firefly_sbx"));
    rate.sleep();
  }
  ros::WallDuration(1.0).sleep();

  // The offline pipeline's ranges from the same (body) ground truth.
  std::vector<double> epochs;
  for (int k = 0; body.front().t_s + k / 5.0 <= body.back().t_s; ++k) epochs.push_back(body.front().t_s + k / 5.0);
  const auto src = pipeline::toaRangeSource(std::string(TIL_SOURCE_DIR) + "/config/scenarios", "mmmagic_indoor_los", "paper", 1);
  const auto expected = src(body, epochs, til::testing::paperStations(5));

  std::lock_guard<std::mutex> l(mu);
  // The last epoch needs a pose after it, so it may be missing.
  ASSERT_GE(toas.size(), epochs.size() - 1);
  ASSERT_EQ(toas.size(), truths.size());
  double sum_err = 0;
  size_t n = 0;
  for (size_t k = 0; k < toas.size(); ++k) {
    const auto& a = toas[k];
    const auto& t = truths[k];
    EXPECT_EQ(a.header.frame_id, "map");
    EXPECT_NEAR(a.header.stamp.toSec(), body.front().t_s + 0.2 * k, 1e-8) << "epoch " << k << " is off the 5 Hz grid";
    ASSERT_EQ(a.ranges.size(), 5u);
    // The LOS truth reaches the estimator's input type from /toa_truth only (docs/measurement_models.md).
    const auto from_toa = ros_layer::fromMsg(a), from_truth = ros_layer::fromMsg(t);
    ASSERT_EQ(from_truth.size(), 5u);
    for (size_t i = 0; i < 5; ++i) {
      EXPECT_EQ(from_toa[i].los_truth, LosTruth::kUnknown);
      EXPECT_EQ(from_truth[i].los_truth, expected.at(k * 5 + i).los_truth);
      EXPECT_EQ(from_truth[i].los_truth, LosTruth::kLos);  // the paper scenario is LOS throughout
    }
    for (size_t i = 0; i < 5; ++i) {
      const auto& e = expected.at(k * 5 + i);
      EXPECT_EQ(a.ranges[i].bs_id, uint32_t(e.bs_id));
      EXPECT_NEAR(a.ranges[i].range_m, e.range_m, 1e-6) << "epoch " << k << " BS " << e.bs_id;
      EXPECT_NEAR(a.ranges[i].sigma_m, e.sigma_m, 1e-9);
      EXPECT_TRUE(std::isnan(a.ranges[i].true_range_m)) << "/toa must not carry the truth";
      EXPECT_NEAR(t.ranges[i].true_range_m, e.true_range_m, 1e-6);
      EXPECT_NEAR(t.ranges[i].error_m, e.range_m - e.true_range_m, 1e-6);
      EXPECT_NEAR(t.ranges[i].bs_position.x, til::testing::paperPositions(5)[i].p_in_world.x(), 1e-12);
      // Report fields: the paper scenario measures TOA in LOS with perfect clocks; the truth is only on /toa_truth.
      EXPECT_EQ(a.ranges[i].type, 0u);
      EXPECT_EQ(a.ranges[i].ref_bs_id, 0u);
      if (a.ranges[i].detected) {
        EXPECT_GT(a.ranges[i].snr_db, 0.0) << "10 dB per RE before the LOS share";
      }
      EXPECT_TRUE(std::isnan(a.ranges[i].rsrp_dbm)) << "no link budget in the paper scenario";
      EXPECT_TRUE(std::isnan(a.ranges[i].first_path_excess_m));
      EXPECT_TRUE(t.ranges[i].los);
      EXPECT_NEAR(t.ranges[i].first_path_excess_m, 0.0, 1e-9) << "the LOS tap is the first path";
      EXPECT_EQ(t.ranges[i].rx_clock_offset_ns, 0.0);
      EXPECT_EQ(t.ranges[i].bs_clock_offset_ns, 0.0);
      sum_err += t.ranges[i].error_m * t.ranges[i].error_m;
      ++n;
    }
  }
  // mmMAGIC in paper mode: ~0.18 m range error std (PAPER_FACTS Table II); generous bounds for 75 samples.
  const double rms = std::sqrt(sum_err / double(n));
  EXPECT_GT(rms, 0.05);
  EXPECT_LT(rms, 0.4);
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_toa_generator_interface");
  ros::AsyncSpinner spinner(1);
  spinner.start();
  const int r = RUN_ALL_TESTS();
  ros::shutdown();
  return r;
}
