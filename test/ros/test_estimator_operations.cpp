// rostest node for estimator_node's operation services: a synthetic flight played in real time (2x); ~set_pose
// with bad input is refused with the field named and the run untouched; in the middle of the playback ~set_pose
// re-initialises at a pose 0.5 m off the truth, the odometry then follows that pose and the run goes on; ~get_state
// returns the last odometry; ~reset restarts from the ground truth.
#include <diagnostic_msgs/DiagnosticArray.h>
#include <geometry_msgs/PoseStamped.h>
#include <gtest/gtest.h>
#include <nav_msgs/Odometry.h>
#include <ros/ros.h>
#include <std_srvs/Trigger.h>

#include <mutex>

#include "flight_player.h"
#include "toa_imu_localization/GetState.h"
#include "toa_imu_localization/SetPose.h"
#include "toa_imu_localization/ToaRangeArray.h"
#include "toa_imu_localization/sim/synthetic.h"
#include "toa_imu_localization/ros/conversions.h"
#include "helpers/stations.h"

using namespace til;
using til::testing::st;

namespace {
std::mutex mu;
std::vector<nav_msgs::Odometry> odoms;


Vec3 pos(const nav_msgs::Odometry& o) {
  return Vec3(o.pose.pose.position.x, o.pose.pose.position.y, o.pose.pose.position.z);
}

// Odometry messages with stamps in (a, b].
std::vector<nav_msgs::Odometry> between(double a, double b) {
  std::lock_guard<std::mutex> l(mu);
  std::vector<nav_msgs::Odometry> out;
  for (const auto& o : odoms)
    if (o.header.stamp.toSec() > a && o.header.stamp.toSec() <= b) out.push_back(o);
  return out;
}

// The largest stamp gap between consecutive odometry messages in (a, b].
double largestGap(double a, double b) {
  const auto v = between(a, b);
  double g = 0.0;
  for (size_t i = 1; i < v.size(); ++i) g = std::max(g, v[i].header.stamp.toSec() - v[i - 1].header.stamp.toSec());
  return g;
}

toa_imu_localization::SetPose goodRequest(const Pose3& p) {
  toa_imu_localization::SetPose s;
  s.request.pose.header.frame_id = "map";
  s.request.pose.pose.pose = ros_layer::toPoseMsg(p);
  for (int i = 0; i < 6; ++i) s.request.pose.pose.covariance[7 * i] = i < 3 ? 0.01 : 1e-4;
  return s;
}
}  // namespace

TEST(EstimatorOperations, SetPoseMidRunFollowsTheGivenPoseAndTheRunGoesOn) {
  ros::NodeHandle nh;
  auto imu = nh.advertise<sensor_msgs::Imu>("/imu0", 1000);
  auto toa = nh.advertise<toa_imu_localization::ToaRangeArray>("/toa", 100);
  auto gt = nh.advertise<geometry_msgs::PoseStamped>("/gt_pose", 1000);
  auto s1 = nh.subscribe<nav_msgs::Odometry>("/odometry", 5000, [&](const nav_msgs::OdometryConstPtr& m) {
    std::lock_guard<std::mutex> l(mu);
    odoms.push_back(*m);
  });
  ASSERT_TRUE(ros::service::waitForService("/estimator_node/set_pose", ros::Duration(20.0)));
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(20.0);
  while ((imu.getNumSubscribers() == 0 || toa.getNumSubscribers() == 0 || gt.getNumSubscribers() == 0 ||
          s1.getNumPublishers() == 0) && ros::WallTime::now() < deadline)
    ros::WallDuration(0.05).sleep();
  ASSERT_GT(imu.getNumSubscribers(), 0u);
  auto set_pose = nh.serviceClient<toa_imu_localization::SetPose>("/estimator_node/set_pose");
  auto get_state = nh.serviceClient<toa_imu_localization::GetState>("/estimator_node/get_state");
  auto reset = nh.serviceClient<std_srvs::Trigger>("/estimator_node/reset");

  synthetic::FlightOptions fo;
  fo.duration_s = 9.0;
  const auto flight = synthetic::generateFlight(fo);
  const auto& gtr = flight.dataset.groundtruth;
  const double t0 = gtr.front().t_s;
  auto truth = [&](double t) { return gtr[size_t(std::round((t - t0) * 200.0))].p_body_in_world; };
  til::testing::playFlight(flight, t0, t0 + 2.0, t0, imu, toa, gt, false);

  // Bad input: refused, the field named, the estimator untouched (no reset: the odometry goes on without a gap).
  {
    auto s = goodRequest(Pose3{});
    s.request.pose.pose.pose.position.y = std::numeric_limits<double>::quiet_NaN();
    ASSERT_TRUE(set_pose.call(s));
    EXPECT_FALSE(s.response.success);
    EXPECT_NE(s.response.message.find("position.y"), std::string::npos) << s.response.message;
    auto c = goodRequest(Pose3{});
    c.request.pose.pose.covariance[7 * 4] = -1.0;  // pitch variance < 0
    ASSERT_TRUE(set_pose.call(c));
    EXPECT_FALSE(c.response.success);
    EXPECT_NE(c.response.message.find("positive definite"), std::string::npos) << c.response.message;
    auto q = goodRequest(Pose3{});
    q.request.pose.pose.pose.orientation.w = 2.0;
    ASSERT_TRUE(set_pose.call(q));
    EXPECT_FALSE(q.response.success);
    EXPECT_NE(q.response.message.find("orientation"), std::string::npos) << q.response.message;
  }
  til::testing::playFlight(flight, t0 + 2.0, t0 + 4.0, t0, imu, toa, gt, false);
  ros::WallDuration(0.2).sleep();
  // The refused calls changed nothing: 200 Hz without a gap, close to the truth (noise-free ranges).
  EXPECT_LT(largestGap(t0 + 1.0, t0 + 4.0), 0.011);
  for (const auto& o : between(t0 + 3.0, t0 + 4.0))
    ASSERT_LT((pos(o) - truth(o.header.stamp.toSec())).norm(), 0.1) << "before set_pose";
  {
    toa_imu_localization::GetState g;
    ASSERT_TRUE(get_state.call(g));
    EXPECT_TRUE(g.response.initialized);
    const auto last = between(t0 + 3.9, t0 + 4.0);
    ASSERT_FALSE(last.empty());
    EXPECT_NEAR(g.response.odometry.header.stamp.toSec(), last.back().header.stamp.toSec(), 1e-6);
    EXPECT_LT((pos(g.response.odometry) - pos(last.back())).norm(), 1e-9);
    EXPECT_GT(g.response.odometry.pose.covariance[0], 0.0);
  }

  // set_pose 0.5 m off the truth at the next TOA epoch (t0 + 4.0, where the new node grid starts).
  const Vec3 offset(0.5, 0.0, 0.0);
  const size_t k4 = size_t(std::round(4.0 * 200.0));
  auto s = goodRequest(Pose3{gtr[k4].q_world_body.toRotationMatrix(), gtr[k4].p_body_in_world + offset});
  ASSERT_TRUE(set_pose.call(s));
  EXPECT_TRUE(s.response.success) << s.response.message;
  til::testing::playFlight(flight, t0 + 4.0, t0 + 6.0, t0, imu, toa, gt, false);
  ros::WallDuration(0.2).sleep();
  // Right after: the odometry follows the given pose, not the truth. The prior on the new first node (0.01 m)
  // outweighs the ranges (0.1 m) for these first epochs; 0.1 m leaves room for 0.3 s of IMU propagation from the
  // previous estimate's velocity.
  const auto after = between(t0 + 4.0, t0 + 4.3);
  ASSERT_GT(after.size(), 40u) << "odometry resumes within the first TOA epoch";
  for (const auto& o : after) {
    const double t = o.header.stamp.toSec();
    EXPECT_LT((pos(o) - (truth(t) + offset)).norm(), 0.1) << "t - t0 = " << t - t0;
    EXPECT_GT((pos(o) - truth(t)).norm(), 0.4) << "t - t0 = " << t - t0;
  }
  // The run goes on: odometry at 200 Hz to the end of the segment.
  EXPECT_LT(largestGap(t0 + 4.3, t0 + 6.0), 0.011);
  EXPECT_GE(between(t0 + 4.0, t0 + 6.0).back().header.stamp.toSec(), t0 + 5.99);

  // ~reset: restart as at the beginning (ground truth): the odometry is back on the truth.
  std_srvs::Trigger r;
  ASSERT_TRUE(reset.call(r));
  EXPECT_TRUE(r.response.success) << r.response.message;
  til::testing::playFlight(flight, t0 + 6.0, t0 + 8.0, t0, imu, toa, gt, false);
  ros::WallDuration(0.2).sleep();
  const auto late = between(t0 + 6.5, t0 + 8.0);
  ASSERT_GT(late.size(), 250u);
  for (const auto& o : late) ASSERT_LT((pos(o) - truth(o.header.stamp.toSec())).norm(), 0.1) << "after reset";
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_estimator_operations");
  ros::AsyncSpinner spinner(2);
  spinner.start();
  const int r = RUN_ALL_TESTS();
  ros::shutdown();
  return r;
}
