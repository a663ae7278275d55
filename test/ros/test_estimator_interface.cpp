// rostest node for estimator_node: publish IMU + TOA + ground truth of a synthetic flight, expect odometry at
// IMU rate, the smoothed path on the 10 Hz node grid, tf map -> base_link, markers, status; bad input (NaN IMU,
// unknown BS id) is counted, not fatal; a backwards time jump resets the estimator.
#include <diagnostic_msgs/DiagnosticArray.h>
#include <geometry_msgs/PoseStamped.h>
#include <gtest/gtest.h>
#include <nav_msgs/Odometry.h>
#include <nav_msgs/Path.h>
#include <ros/ros.h>
#include <tf2_ros/transform_listener.h>
#include <visualization_msgs/MarkerArray.h>

#include <mutex>
#include <set>

#include "flight_player.h"
#include "toa_imu_localization/ToaRangeArray.h"
#include "toa_imu_localization/sim/synthetic.h"
#include "toa_imu_localization/ros/conversions.h"
#include "helpers/stations.h"

using namespace til;
using til::testing::st;

namespace {
std::mutex mu;
std::vector<nav_msgs::Odometry> odoms;
nav_msgs::Path last_path;
std::set<std::string> marker_ns;
size_t statuses = 0;
std::string last_rejected;

}  // namespace

TEST(EstimatorInterface, OdometryPathTfMarkersStatus) {
  ros::NodeHandle nh;
  auto imu = nh.advertise<sensor_msgs::Imu>("/imu0", 1000);
  auto toa = nh.advertise<toa_imu_localization::ToaRangeArray>("/toa", 100);
  auto gt = nh.advertise<geometry_msgs::PoseStamped>("/gt_pose", 1000);
  auto s1 = nh.subscribe<nav_msgs::Odometry>("/odometry", 5000, [&](const nav_msgs::OdometryConstPtr& m) {
    std::lock_guard<std::mutex> l(mu);
    odoms.push_back(*m);
  });
  auto s2 = nh.subscribe<nav_msgs::Path>("/path", 10, [&](const nav_msgs::PathConstPtr& m) {
    std::lock_guard<std::mutex> l(mu);
    last_path = *m;
  });
  auto s3 = nh.subscribe<visualization_msgs::MarkerArray>("/markers", 100, [&](const visualization_msgs::MarkerArrayConstPtr& m) {
    std::lock_guard<std::mutex> l(mu);
    for (const auto& x : m->markers) {
      marker_ns.insert(x.ns);
      EXPECT_EQ(x.header.frame_id, "map");
    }
  });
  auto s4 = nh.subscribe<diagnostic_msgs::DiagnosticArray>("/estimator_status", 100, [&](const diagnostic_msgs::DiagnosticArrayConstPtr& m) {
    std::lock_guard<std::mutex> l(mu);
    ++statuses;
    for (const auto& kv : m->status.at(0).values)
      if (kv.key == "rejected_inputs") last_rejected = kv.value;
  });
  tf2_ros::Buffer tf_buffer;
  tf2_ros::TransformListener tf_listener(tf_buffer);
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(20.0);
  while ((imu.getNumSubscribers() == 0 || toa.getNumSubscribers() == 0 || gt.getNumSubscribers() == 0 ||
          s1.getNumPublishers() == 0 || s2.getNumPublishers() == 0 || s3.getNumPublishers() == 0) &&
         ros::WallTime::now() < deadline)
    ros::WallDuration(0.05).sleep();
  ASSERT_GT(imu.getNumSubscribers(), 0u) << "estimator_node did not subscribe to /imu0";

  synthetic::FlightOptions fo;
  fo.duration_s = 4.0;
  const auto flight = synthetic::generateFlight(fo);
  const double t0 = flight.dataset.groundtruth.front().t_s;  // 1.0 s
  til::testing::playFlight(flight, t0, t0 + 4.0, t0, imu, toa, gt, true);
  ros::WallDuration(1.5).sleep();  // the path is published at 2 Hz

  {
    std::lock_guard<std::mutex> l(mu);
    ASSERT_GT(odoms.size(), 600u) << "odometry should come at the IMU rate (800 IMU samples published)";
    double prev = -1;
    for (const auto& o : odoms) {
      EXPECT_EQ(o.header.frame_id, "map");
      EXPECT_EQ(o.child_frame_id, "base_link");
      EXPECT_GT(o.header.stamp.toSec(), prev);
      prev = o.header.stamp.toSec();
    }
    // IMU rate: 200 Hz in message time.
    const double span = odoms.back().header.stamp.toSec() - odoms.front().header.stamp.toSec();
    EXPECT_NEAR((odoms.size() - 1) / span, 200.0, 5.0);
    EXPECT_GE(odoms.back().header.stamp.toSec(), t0 + 3.9);
    EXPECT_GT(odoms.back().pose.covariance[0], 0.0);  // position variance known
    // Path: frame map, nodes on the 10 Hz grid from t0.
    ASSERT_GE(last_path.poses.size(), 35u);
    EXPECT_EQ(last_path.header.frame_id, "map");
    for (size_t k = 0; k < last_path.poses.size(); ++k)
      EXPECT_NEAR(last_path.poses[k].header.stamp.toSec(), t0 + 0.1 * k, 1e-6);
    // Close to the truth (noise-free ranges, 5 BSs).
    const auto& pe = last_path.poses.back().pose.position;
    const double tl = last_path.poses.back().header.stamp.toSec();
    const auto& g = flight.dataset.groundtruth[size_t(std::round((tl - t0) * 200.0))];
    EXPECT_LT((Vec3(pe.x, pe.y, pe.z) - g.p_body_in_world).norm(), 0.2);
    EXPECT_TRUE(marker_ns.count("base_stations"));
    EXPECT_TRUE(marker_ns.count("base_station_labels"));
    EXPECT_TRUE(marker_ns.count("range_rays"));
    EXPECT_TRUE(marker_ns.count("covariance"));
    EXPECT_GE(statuses, 30u);
    EXPECT_GE(std::stoi(last_rejected), 2) << "NaN IMU and unknown BS id must be counted";
  }
  ASSERT_TRUE(tf_buffer.canTransform("map", "base_link", ros::Time(0), ros::Duration(1.0)));
  const auto tf = tf_buffer.lookupTransform("map", "base_link", ros::Time(0));
  EXPECT_NEAR(tf.header.stamp.toSec(), odoms.back().header.stamp.toSec(), 1e-6);

  // Backwards time jump (a bag restarted with --loop): the estimator resets and runs again from the new start.
  size_t before;
  {
    std::lock_guard<std::mutex> l(mu);
    before = odoms.size();
  }
  til::testing::playFlight(flight, t0, t0 + 1.5, t0, imu, toa, gt, false);
  ros::WallDuration(0.5).sleep();
  std::lock_guard<std::mutex> l(mu);
  ASSERT_GT(odoms.size(), before + 100) << "no odometry after the time jump: the estimator did not recover";
  EXPECT_LT(odoms.back().header.stamp.toSec(), t0 + 1.6);
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_estimator_interface");
  ros::AsyncSpinner spinner(2);
  spinner.start();
  const int r = RUN_ALL_TESTS();
  ros::shutdown();
  return r;
}
