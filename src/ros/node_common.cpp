#include "toa_imu_localization/ros/node_common.h"

namespace til {
namespace ros_layer {

ros::Time stampOf(double t_s) {
  ros::Time r;
  r.fromSec(t_s);
  return r;
}

double msSince(const ros::WallTime& t) { return (ros::WallTime::now() - t).toSec() * 1000.0; }

}  // namespace ros_layer
}  // namespace til
