// Shared body of the pf_node / eskf_node interface tests (test_pf_node_interface.cpp, test_eskf_node_interface.cpp),
// after test_estimator_interface.cpp: publish IMU + TOA + PoseStamped ground truth of a synthetic flight; expect
// odometry on the 10 Hz epoch grid from the first TOA stamp with the configured frames and a covariance, tf
// map -> base_link_<name> at the newest stamp, a status per epoch; for the PF a PoseArray of the particles with the
// odometry's stamps. A NaN IMU sample and a range of an unknown BS are counted, not fatal.
#pragma once

#include <diagnostic_msgs/DiagnosticArray.h>
#include <geometry_msgs/PoseArray.h>
#include <geometry_msgs/PoseStamped.h>
#include <gtest/gtest.h>
#include <nav_msgs/Odometry.h>
#include <ros/ros.h>
#include <tf2_ros/transform_listener.h>

#include <limits>
#include <mutex>

#include "flight_player.h"
#include "toa_imu_localization/ToaRangeArray.h"
#include "toa_imu_localization/sim/synthetic.h"
#include "toa_imu_localization/ros/conversions.h"
#include "helpers/stations.h"

namespace baseline_interface {

using namespace til;

using til::testing::st;

inline void run(const std::string& name) {
  const bool pf = name == "pf";
  const std::string child = "base_link_" + name;
  std::mutex mu;
  std::vector<nav_msgs::Odometry> odoms;
  std::vector<geometry_msgs::PoseArray> clouds;
  size_t statuses = 0;
  int last_rejected = -1;
  ros::NodeHandle nh;
  auto imu = nh.advertise<sensor_msgs::Imu>("/imu0", 1000);
  auto toa = nh.advertise<toa_imu_localization::ToaRangeArray>("/toa", 100);
  auto gt = nh.advertise<geometry_msgs::PoseStamped>("/gt_pose", 1000);
  auto s1 = nh.subscribe<nav_msgs::Odometry>("/" + name + "/odometry", 1000, [&](const nav_msgs::OdometryConstPtr& m) {
    std::lock_guard<std::mutex> l(mu);
    odoms.push_back(*m);
  });
  ros::Subscriber s2;
  if (pf)
    s2 = nh.subscribe<geometry_msgs::PoseArray>("/pf/particles", 1000, [&](const geometry_msgs::PoseArrayConstPtr& m) {
      std::lock_guard<std::mutex> l(mu);
      clouds.push_back(*m);
    });
  auto s3 = nh.subscribe<diagnostic_msgs::DiagnosticArray>("/" + name + "/status", 1000,
                                                           [&](const diagnostic_msgs::DiagnosticArrayConstPtr& m) {
    std::lock_guard<std::mutex> l(mu);
    ++statuses;
    for (const auto& kv : m->status.at(0).values)
      if (kv.key == "rejected_inputs") last_rejected = std::stoi(kv.value);
  });
  tf2_ros::Buffer tf_buffer;
  tf2_ros::TransformListener tf_listener(tf_buffer);
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(15.0);
  while ((imu.getNumSubscribers() == 0 || toa.getNumSubscribers() == 0 || gt.getNumSubscribers() == 0 ||
          s1.getNumPublishers() == 0 || s3.getNumPublishers() == 0 || (pf && s2.getNumPublishers() == 0)) &&
         ros::WallTime::now() < deadline)
    ros::WallDuration(0.05).sleep();
  ASSERT_GT(imu.getNumSubscribers(), 0u) << name << "_node did not subscribe to /imu0";
  ros::WallDuration(0.3).sleep();  // let the subscriber connections settle

  synthetic::FlightOptions fo;
  fo.duration_s = 3.0;
  const auto flight = synthetic::generateFlight(fo);
  const double t0 = flight.dataset.groundtruth.front().t_s;
  til::testing::playFlight(flight, t0, t0 + 3.0, t0, imu, toa, gt, true);
  ros::WallDuration(0.7).sleep();

  std::lock_guard<std::mutex> l(mu);
  ASSERT_GE(odoms.size(), 25u) << "odometry should come at the 10 Hz epoch rate (3 s published)";
  for (size_t k = 0; k < odoms.size(); ++k) {
    const auto& o = odoms[k];
    EXPECT_EQ(o.header.frame_id, "map");
    EXPECT_EQ(o.child_frame_id, child);
    // The epoch grid starts at the first TOA stamp (= t0; the initial state itself is not published).
    EXPECT_NEAR(o.header.stamp.toSec(), t0 + 0.1 * double(k + 1), 1e-6) << "odometry " << k;
    EXPECT_GT(o.pose.covariance[0], 0.0);
    EXPECT_GT(o.pose.covariance[35], 0.0);
  }
  const double span = odoms.back().header.stamp.toSec() - odoms.front().header.stamp.toSec();
  EXPECT_NEAR(double(odoms.size() - 1) / span, 10.0, 0.1);
  const auto& pe = odoms.back().pose.pose.position;
  const double tl = odoms.back().header.stamp.toSec();
  const auto& g = flight.dataset.groundtruth[size_t(std::round((tl - t0) * 200.0))];
  EXPECT_LT((Vec3(pe.x, pe.y, pe.z) - g.p_body_in_world).norm(), 0.3) << "far from the truth with noise-free ranges";
  EXPECT_GE(statuses, odoms.size() - 1);
  EXPECT_GE(last_rejected, 2) << "NaN IMU and unknown BS id must be counted";
  if (pf) {
    ASSERT_GE(clouds.size(), odoms.size() - 1);
    for (const auto& c : clouds) {
      EXPECT_EQ(c.header.frame_id, "map");
      EXPECT_GT(c.poses.size(), 100u);
      EXPECT_LE(c.poses.size(), 500u);  // particles_published: a subsample of the 1000 particles
    }
    EXPECT_NEAR(clouds.back().header.stamp.toSec(), odoms.back().header.stamp.toSec(), 1e-9);
  }
  ASSERT_TRUE(tf_buffer.canTransform("map", child, ros::Time(0), ros::Duration(1.0)));
  const auto tf = tf_buffer.lookupTransform("map", child, ros::Time(0));
  EXPECT_NEAR(tf.header.stamp.toSec(), odoms.back().header.stamp.toSec(), 1e-6);
  EXPECT_NEAR(tf.transform.translation.x, pe.x, 1e-9);
}

inline int main(int argc, char** argv, const char* node) {
  ::testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, node);
  ros::AsyncSpinner spinner(2);
  spinner.start();
  const int r = RUN_ALL_TESTS();
  ros::shutdown();
  return r;
}

}  // namespace baseline_interface
