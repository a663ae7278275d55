// The ROS interface tests' one flight player: publishes [t_begin, t_end) of a synthetic flight at 2x real time,
// 200 Hz IMU and PoseStamped ground truth, and 5 Hz noise-free TOA (sigma 0.1 m) to the paper's five stations on the
// grid from t_grid0. With bad_input, IMU sample 300 has a NaN and epoch 3 a range of an unknown station (99): both
// must be counted by the node, never fatal.
#pragma once

#include <geometry_msgs/PoseStamped.h>
#include <ros/ros.h>

#include <cmath>
#include <limits>

#include "helpers/stations.h"
#include "toa_imu_localization/ToaRangeArray.h"
#include "toa_imu_localization/sim/synthetic.h"
#include "toa_imu_localization/ros/conversions.h"

namespace til {
namespace testing {

inline ros::Time st(double t) {
  ros::Time r;
  r.fromSec(t);
  return r;
}

inline void playFlight(const synthetic::SyntheticFlight& f, double t_begin, double t_end, double t_grid0,
                       ros::Publisher& imu, ros::Publisher& toa, ros::Publisher& gt, bool bad_input) {
  const auto bss = paperPositions(5);
  ros::Rate rate(400.0);  // 2x real time
  const auto& ds = f.dataset;
  for (size_t i = 0; i < ds.imu.size() && ros::ok(); ++i) {
    const double t = ds.imu[i].t_s;
    if (t < t_begin || t >= t_end) continue;
    geometry_msgs::PoseStamped p;
    p.header.stamp = st(t);
    p.header.frame_id = "map";
    p.pose = ros_layer::toPoseMsg(Pose3{ds.groundtruth[i].q_world_body.toRotationMatrix(), ds.groundtruth[i].p_body_in_world});
    gt.publish(p);
    auto m = ros_layer::toImuMsg(ds.imu[i], "imu4");
    if (bad_input && i == 300) m.linear_acceleration.x = std::numeric_limits<double>::quiet_NaN();
    imu.publish(m);
    const double k = std::round((t - t_grid0) / 0.2);
    if (std::abs(t - (t_grid0 + 0.2 * k)) < 1e-6) {
      toa_imu_localization::ToaRangeArray a;
      a.header.stamp = st(t);
      a.header.frame_id = "map";
      for (const auto& b : bss) {
        RangeMeasurement r;
        r.t_s = t;
        r.bs_id = b.id;
        r.range_m = (ds.groundtruth[i].p_body_in_world - b.p_in_world).norm();
        r.sigma_m = 0.1;
        a.ranges.push_back(ros_layer::toMsg(r, b.p_in_world, false));
      }
      if (bad_input && k == 3) {
        auto x = a.ranges[0];
        x.bs_id = 99;
        a.ranges.push_back(x);
      }
      toa.publish(a);
    }
    rate.sleep();
  }
}

}  // namespace testing
}  // namespace til
