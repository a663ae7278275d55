#include "toa_imu_localization/ros/bag_writer.h"

#include <geometry_msgs/TransformStamped.h>
#include <rosbag/bag.h>
#include <sensor_msgs/Imu.h>

#include <algorithm>
#include <stdexcept>

#include "toa_imu_localization/pipeline/ground_truth_buffer.h"
#include "toa_imu_localization/ros/conversions.h"
#include "toa_imu_localization/ros/ground_truth_input.h"

namespace til {
namespace ros_layer {

namespace {
ros::Time stamp(const std::vector<int64_t>& ns, size_t i, double t_s) {
  ros::Time t;
  if (ns.size() > i) {
    t.sec = uint32_t(ns[i] / 1000000000LL);
    t.nsec = uint32_t(ns[i] % 1000000000LL);
  } else {
    t.fromSec(t_s);
  }
  return t;
}
}  // namespace

BagWriteStats writeEurocBag(const Dataset& data, const std::string& out, const BagWriteOptions& opt) {
  const auto T = pipeline::poseFromRowMajor4x4(opt.T_BS.empty() ? eurocViconTBS() : opt.T_BS);
  if (!T) throw std::runtime_error("T_BS is not a rigid 4x4 transform");
  if (data.imu.empty() || data.groundtruth.empty()) throw std::runtime_error("the dataset has no IMU or no ground truth");
  const double t_start = std::min(data.imu.front().t_s, data.groundtruth.front().t_s);
  // The duration counts from the first ground-truth pose (where the estimator and offline_run --duration start).
  const double t_stop = opt.duration_s > 0 ? data.groundtruth.front().t_s + opt.duration_s : 1e300;
  rosbag::Bag bag;
  try {
    bag.open(out, rosbag::bagmode::Write);
  } catch (const std::exception& e) {
    throw std::runtime_error("cannot write " + out + ": " + e.what());
  }
  BagWriteStats st;
  st.t_begin = t_start;
  // Interleave by time so that the bag's index order is the playback order.
  size_t i = 0, j = 0;
  uint32_t imu_seq = 0, gt_seq = 0;
  // rosbag play plays by record time: keep it non-decreasing so that IMU samples out of order (a shuffle fault)
  // reach the subscriber in the order of the dataset, with their own header stamps.
  ros::Time record;
  while (i < data.imu.size() || j < data.groundtruth.size()) {
    const bool take_imu = j >= data.groundtruth.size() ||
                          (i < data.imu.size() && data.imu[i].t_s <= data.groundtruth[j].t_s);
    if (take_imu) {
      const auto& s = data.imu[i];
      if (s.t_s > t_stop) { i = data.imu.size(); continue; }
      sensor_msgs::Imu m = toImuMsg(s, "imu4");
      m.header.stamp = stamp(data.imu_stamps_ns, i, s.t_s);
      m.header.seq = imu_seq++;
      record = std::max(record, m.header.stamp);
      bag.write(opt.imu_topic, record, m);
      ++st.imu;
      st.t_end = std::max(st.t_end, s.t_s);
      ++i;
    } else {
      const auto& g = data.groundtruth[j];
      if (g.t_s > t_stop) { j = data.groundtruth.size(); continue; }
      geometry_msgs::TransformStamped m =
          toTransformMsg(pipeline::markerFromBody(g, *T), "world", "vicon/firefly_sbx/firefly_sbx");
      m.header.stamp = stamp(data.groundtruth_stamps_ns, j, g.t_s);
      m.header.seq = gt_seq++;
      record = std::max(record, m.header.stamp);
      bag.write(opt.gt_topic, record, m);
      ++st.groundtruth;
      st.t_end = std::max(st.t_end, g.t_s);
      ++j;
    }
  }
  bag.close();
  return st;
}

}  // namespace ros_layer
}  // namespace til
