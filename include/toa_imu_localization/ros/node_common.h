/// @file node_common.h
/// @brief Pieces shared by the estimator node and the baseline nodes (pf_node, eskf_node): stamps, the
///        initialisation keys and the initial-state logic (ground truth at the first TOA epoch, configured, or static
///        IMU levelling), and the IMU hold that gives an estimator the offline runner's input order.
#pragma once

#include <ros/time.h>

#include <deque>
#include <string>
#include <vector>

#include "toa_imu_localization/common/types.h"
#include "toa_imu_localization/pipeline/ground_truth_buffer.h"
#include "toa_imu_localization/pipeline/stream_estimator.h"
#include "toa_imu_localization/ros/param_reader.h"

namespace til {
namespace ros_layer {

ros::Time stampOf(double t_s);
double msSince(const ros::WallTime& t);

/// Initialisation keys (config/estimator.yaml, config/pf.yaml, config/eskf.yaml).
struct InitConfig {
  std::string init_mode = "ground_truth";  ///< ground_truth | config | static_imu
  std::vector<double> initial_position_m{0, 0, 0};
  std::vector<double> initial_rpy_rad{0, 0, 0};
  std::vector<double> initial_velocity_mps{0, 0, 0};
  std::vector<double> initial_gyro_bias_radps{0, 0, 0};
  std::vector<double> initial_acc_bias_mps2{0, 0, 0};
  double static_window_s = 1.0;
  void read(ParamReader& r);
  /// Value checks (problems go to r).
  void check(ParamReader& r, bool use_ground_truth) const;
};

/// Outcome of one attempt to build the initial state.
struct InitAttempt {
  bool ready = false;             ///< x0 is valid: initialise now
  pipeline::NavState x0;
  std::string warn_reason, warn;  ///< non-empty: a problem worth a (rate-limited) warning; the attempt is retried
};

/// The initial state from the data received so far, or not ready yet:
///  - ground_truth: the ground-truth pose interpolated at the first TOA epoch the ground truth covers (earlier epochs
///    are dropped from toa_before_init), velocity from the buffer's quadratic fit (GroundTruthBuffer::initialStateAt);
///  - config: initial_* keys at *first_toa_t;
///  - static_imu: levelling + gyro bias over static_window_s of IMU, started at the first TOA epoch after the window.
/// *first_toa_t is the first TOA stamp received (< 0: none); it is updated to the start epoch or reset to -1.
InitAttempt initialStateFor(const InitConfig& c, const pipeline::GroundTruthBuffer& gt,
                            std::deque<RangeMeasurement>* toa_before_init, std::vector<ImuSample>* static_window,
                            double* first_toa_t);

/// Pops and hands to process() every held IMU sample whose TOA epoch (at or before it, epochs every toa_period_s)
/// has arrived (last_toa_t), or that has waited toa_wait_s of IMU time, or all of them with flush; non-finite
/// stamps pass at once (the estimator counts them).
template <class F>
void releaseHeldImu(std::deque<ImuSample>* hold, double last_toa_t, double last_imu_t, double toa_period_s,
                    double toa_wait_s, bool flush, F&& process) {
  while (!hold->empty()) {
    const ImuSample& s = hold->front();
    const bool toa_in = s.t_s < last_toa_t + toa_period_s - 1e-4;  // every epoch <= s.t_s has arrived
    const bool waited = last_imu_t - s.t_s >= toa_wait_s;
    if (!(flush || toa_in || waited || !std::isfinite(s.t_s))) break;
    const ImuSample x = s;
    hold->pop_front();
    process(x);
  }
}

/// Header sequence bookkeeping: messages received and the gaps (dropped messages upstream or in the queue).
struct SeqCounter {
  size_t messages = 0, gaps = 0;
  uint32_t last = 0;
  bool have = false;
  void add(uint32_t seq) {
    ++messages;
    if (have && seq > last + 1) gaps += seq - last - 1;
    last = seq;
    have = true;
  }
};

}  // namespace ros_layer
}  // namespace til
