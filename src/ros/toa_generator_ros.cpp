#include "toa_imu_localization/ros/toa_generator_ros.h"

#include <algorithm>
#include <stdexcept>

#include "toa_imu_localization/ToaRangeArray.h"
#include "toa_imu_localization/ros/conversions.h"

namespace til {
namespace ros_layer {

ToaGeneratorRos::ToaGeneratorRos(ros::NodeHandle& nh, ros::NodeHandle& pnh) {
  ParamReader r(pnh);
  if (!cfg_.read(r).empty()) throw std::invalid_argument(r.report());
  gen_ = std::make_unique<radio::ToaGenerator>(cfg_.generator);
  // As the estimator's TOA subscriber queue: a burst of epochs (a fast playback) is not dropped on the way.
  toa_pub_ = nh.advertise<toa_imu_localization::ToaRangeArray>(cfg_.toa_topic, 2000);
  truth_pub_ = nh.advertise<toa_imu_localization::ToaRangeArray>(cfg_.truth_topic, 2000);
  gt_in_ = std::make_unique<GroundTruthInput>(nh, cfg_.gt, [this](const StampedPose& p) { onGroundTruth(p); });
  watch_ = std::make_unique<TopicWatch>(cfg_.gt.topic, cfg_.missing_topic_warn_s);
  watch_timer_ = nh.createWallTimer(ros::WallDuration(1.0), [this](const ros::WallTimerEvent&) { watch_->check(); });
  ROS_INFO("toa_generator: scenario %s, mode %s, %zu BSs, seed %d, %.1f Hz, ground truth %s (%s%s)",
           cfg_.scenario.c_str(), cfg_.mode.c_str(), cfg_.generator.base_stations.size(), cfg_.seed,
           cfg_.generator.epoch_rate_hz, cfg_.gt.topic.c_str(), cfg_.gt.type.c_str(),
           cfg_.gt.is_marker ? ", Vicon marker: T_BS applied" : ", body pose");
  if (!cfg_.fault_spec.empty()) ROS_WARN("toa_generator: injecting faults %s", cfg_.fault_spec.str().c_str());
}

void ToaGeneratorRos::warn(const std::string& reason, const std::string& what) {
  if (rejected_.add(reason))
    ROS_WARN("toa_generator: %s (%s, %zu so far)", what.c_str(), reason.c_str(), rejected_.count(reason));
}

void ToaGeneratorRos::restartGrid(const std::string& why) {
  ROS_WARN("toa_generator: %s: restarting the epoch grid", why.c_str());
  gt_.clear();
  have_first_ = false;
}

void ToaGeneratorRos::onGroundTruth(const StampedPose& body) {
  watch_->received();
  if (!gt_.empty() && body.t_s < gt_.back().t_s - cfg_.reset_on_time_jump_s)
    restartGrid("ground-truth time jumped back by " + std::to_string(gt_.back().t_s - body.t_s) + " s");
  if (!gt_.add(body)) {
    const bool finite = std::isfinite(body.t_s) && body.p_body_in_world.allFinite() && body.q_world_body.coeffs().allFinite();
    if (!finite || body.q_world_body.norm() < 1e-6) warn("gt_invalid", "ground-truth pose with NaN/Inf or zero quaternion dropped");
    else warn("gt_not_increasing", "ground-truth stamp " + std::to_string(body.t_s) + " not after the previous one: dropped");
    return;
  }
  if (!have_first_) {
    have_first_ = true;
    t_first_ = body.t_s;
    next_k_ = 0;
    // Fault times count from the first ground-truth pose, as offline_run --fault counts them.
    if (!cfg_.fault_spec.empty()) faults_ = std::make_unique<pipeline::RangeFaults>(cfg_.fault_spec, t_first_);
  }
  // The epoch stamps of pipeline::toaRangeSource: it hands generateSeries the rate 1 / (epoch[1] - epoch[0]) with
  // epoch[k] = t_first + k / rate_hz, so use that same double. The noise streams are seeded from the bits of the
  // stamp, so this is what makes the ranges identical to the offline runner's on the same ground truth.
  const double rate = 1.0 / ((t_first_ + 1.0 / cfg_.generator.epoch_rate_hz) - t_first_);
  for (;;) {
    const double t = t_first_ + static_cast<double>(next_k_) / rate;  // the same expression as sampleTrajectory
    if (!(gt_.back().t_s > t)) break;  // wait for the pose after the epoch
    const auto st = gt_.receiverAt(t, cfg_.generator.antenna_in_body, cfg_.max_gt_gap_s);
    ++next_k_;
    if (!st) {
      warn("gt_gap", "no ground truth bracketing the epoch at t=" + std::to_string(t) + " within max_gt_gap_s: epoch skipped");
      ++seq_;  // a lost epoch: the estimator sees the gap in the sequence and counts it as a dropped message
      continue;
    }
    std::vector<RangeMeasurement> rs;
    std::vector<radio::ToaDiagnostics> reports;
    try {
      reports = gen_->generateReports(t, st->p_rx_in_world, st->v_rx_in_world);
      for (const auto& r : reports) rs.push_back(r.meas);
    } catch (const std::exception& e) {
      warn("geometry", std::string("epoch skipped: ") + e.what());
      continue;
    }
    // Outliers and outages: the epoch's ranges in the order the offline series has them, so that the random stream
    // draws the same values as offline_run --fault on the same ground truth.
    if (faults_) {
      faults_->apply(&rs, &fault_counts_);
      if (rs.empty()) continue;
    }
    toa_imu_localization::ToaRangeArray toa, truth;
    toa.header.stamp.fromSec(t);
    toa.header.frame_id = cfg_.frame_id;
    toa.header.seq = seq_++;
    truth.header = toa.header;
    const auto& bss = gen_->config().base_stations;
    for (const auto& r : rs) {  // by id: an outage removes some stations' ranges
      const auto bs = std::find_if(bss.begin(), bss.end(), [&](const radio::RadioBaseStation& b) { return b.bs.id == r.bs_id; });
      if (bs == bss.end()) continue;
      // The report of the same link (faults may have changed or dropped measurements: keep their values).
      const auto rep = std::find_if(reports.begin(), reports.end(), [&](const radio::ToaDiagnostics& d) { return d.meas.bs_id == r.bs_id; });
      if (rep == reports.end()) {
        toa.ranges.push_back(toMsg(r, bs->bs.p_in_world, false));
        truth.ranges.push_back(toMsg(r, bs->bs.p_in_world, true));
        continue;
      }
      radio::ToaDiagnostics d = *rep;
      d.meas = r;
      toa.ranges.push_back(toMsg(d, bs->bs.p_in_world, false));
      truth.ranges.push_back(toMsg(d, bs->bs.p_in_world, true));
    }
    toa_pub_.publish(toa);
    truth_pub_.publish(truth);
    ++epochs_;
  }
  gt_.pruneBefore(t_first_ + static_cast<double>(next_k_) / rate - 1.0);
}

}  // namespace ros_layer
}  // namespace til
