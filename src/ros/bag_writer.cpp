#include "toa_imu_localization/ros/bag_writer.h"

#include <geometry_msgs/TransformStamped.h>
#include <rosbag/bag.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/Range.h>

#include <algorithm>
#include <stdexcept>

#include "toa_imu_localization/input/ground_truth_buffer.h"
#include "toa_imu_localization/ros/conversions.h"
#include "toa_imu_localization/ros/ground_truth_input.h"

namespace til {
namespace ros_layer {

namespace {
ros::Time stamp(const std::vector<int64_t>& ns, size_t i, double t_s, double offset_s) {
  ros::Time t;
  if (ns.size() > i && offset_s == 0.0) {
    t.sec = uint32_t(ns[i] / 1000000000LL);
    t.nsec = uint32_t(ns[i] % 1000000000LL);
  } else {
    t.fromSec(t_s + offset_s);
  }
  return t;
}
StampedPose shiftedPose(StampedPose p, double offset_s) {
  p.t_s += offset_s;
  return p;
}
}  // namespace

BagWriteStats writeEurocBag(const Dataset& data, const std::string& out, const BagWriteOptions& opt) {
  const auto T = pipeline::poseFromRowMajor4x4(opt.T_BS.empty() ? eurocViconTBS() : opt.T_BS);
  if (!T) throw std::runtime_error("T_BS is not a rigid 4x4 transform");
  if (data.imu.empty()) throw std::runtime_error("the dataset has no IMU samples");
  if (data.groundtruth.empty() && !opt.ranges_only_ok) throw std::runtime_error("the dataset has no ground truth");
  const bool gt = !data.groundtruth.empty();
  const double t_start = gt ? std::min(data.imu.front().t_s, data.groundtruth.front().t_s) : data.imu.front().t_s;
  // The duration counts from the first ground-truth pose (where the estimator and offline_run --duration start),
  // or from the first IMU sample of a flight without ground truth.
  const double t_stop = opt.duration_s > 0 ? (gt ? data.groundtruth.front().t_s : t_start) + opt.duration_s : 1e300;
  // The range arrays by stamp (checked before the bag is opened, so a bad range leaves no file).
  std::vector<toa_imu_localization::ToaRangeArray> toa;
  {
    std::vector<RangeMeasurement> rs = opt.ranges;
    std::stable_sort(rs.begin(), rs.end(), [](const RangeMeasurement& a, const RangeMeasurement& b) { return a.t_s < b.t_s; });
    for (const auto& r : rs) {
      // ToaRange carries the measurement type and the TDOA reference (conversions.cpp), which must be known too.
      if (r.type == MeasurementType::kTdoa && !opt.bs_positions.count(r.ref_bs_id))
        throw std::runtime_error("tdoa at t=" + std::to_string(r.t_s) + " against unknown reference station " +
                                 std::to_string(r.ref_bs_id));
      const auto bs = opt.bs_positions.find(r.bs_id);
      if (bs == opt.bs_positions.end())
        throw std::runtime_error("range at t=" + std::to_string(r.t_s) + " to unknown station " + std::to_string(r.bs_id));
      if (r.t_s > t_stop) break;
      if (toa.empty() || toa.back().header.stamp != ros::Time(r.t_s + opt.time_offset_s)) {
        toa.emplace_back();
        toa.back().header.stamp.fromSec(r.t_s + opt.time_offset_s);
        toa.back().header.frame_id = opt.toa_frame;
        toa.back().header.seq = uint32_t(toa.size() - 1);
      }
      toa.back().ranges.push_back(toMsg(r, bs->second, false));
    }
  }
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
  size_t k = 0, h = 0;
  uint32_t height_seq = 0;
  while (i < data.imu.size() || j < data.groundtruth.size()) {
    // A range array goes in before the IMU sample and pose stamped after it.
    const double t_next = std::min(i < data.imu.size() ? data.imu[i].t_s : 1e300,
                                   j < data.groundtruth.size() ? data.groundtruth[j].t_s : 1e300);
    if (k < toa.size() && toa[k].header.stamp.toSec() - opt.time_offset_s <= t_next) {
      record = std::max(record, toa[k].header.stamp);
      bag.write(opt.toa_topic, record, toa[k]);
      ++st.range_arrays;
      ++k;
      continue;
    }
    // A downward range goes in before the IMU sample stamped at or after it (offline_run's feedAsBag order).
    if (h < opt.heights.size() && opt.heights[h].t_s <= t_next && opt.heights[h].t_s <= t_stop) {
      HeightMeasurement shifted = opt.heights[h];
      shifted.t_s += opt.time_offset_s;
      sensor_msgs::Range m = toRangeMsg(shifted, opt.height_frame, opt.height_min_range_m, opt.height_max_range_m,
                                        opt.height_field_of_view_rad);
      m.header.seq = height_seq++;
      record = std::max(record, m.header.stamp);
      bag.write(opt.height_topic, record, m);
      ++st.heights;
      ++h;
      continue;
    }
    const bool take_imu = j >= data.groundtruth.size() ||
                          (i < data.imu.size() && data.imu[i].t_s <= data.groundtruth[j].t_s);
    if (take_imu) {
      const auto& s = data.imu[i];
      if (s.t_s > t_stop) { i = data.imu.size(); continue; }
      ImuSample shifted = s;  // the message converters stamp from t_s
      shifted.t_s += opt.time_offset_s;
      sensor_msgs::Imu m = toImuMsg(shifted, "imu4");
      m.header.stamp = stamp(data.imu_stamps_ns, i, s.t_s, opt.time_offset_s);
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
          toTransformMsg(pipeline::markerFromBody(shiftedPose(g, opt.time_offset_s), *T), "world",
                         "vicon/firefly_sbx/firefly_sbx");
      m.header.stamp = stamp(data.groundtruth_stamps_ns, j, g.t_s, opt.time_offset_s);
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
