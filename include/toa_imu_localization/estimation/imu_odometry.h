/// @file imu_odometry.h
/// @brief IMU-rate odometry, ROS-free: the newest estimate of the estimator (the anchor: a node's state and its
///        [attitude, position, velocity] covariance) propagated by IMU integration to every IMU sample as it
///        arrives, with the propagated covariance. A new anchor (the next smoother update, whose node lies behind
///        the newest sample because the smoother's input waits for the TOA) re-integrates the samples after its
///        node. The ROS estimator node publishes it as /odometry; the offline runner writes the same trajectory.
///
/// The samples are integrated as the epoch sequencer cuts them (zero-order hold: the interval (t_{i-1}, t_i] is
/// integrated with sample i-1; across a gap longer than max_imu_gap_s with the gap's noise densities), with the
/// graph's own preintegration (backend/preintegration.h), so that at a node time the odometry equals the graph's
/// IMU prediction of that node.
///
/// Covariance: the anchor's 9x9 covariance of [dtheta_body, dp_world, dv_world] carried by the linearised
/// propagation (Forster et al., T-RO 2017, eq. (33) perturbed: dtheta_j = dR^T dtheta_i + dphi,
/// dp_j = dp_i + dt dv_i - R_i [dp]x dtheta_i + R_i dp_pre, dv_j = dv_i - R_i [dv]x dtheta_i + R_i dv_pre) plus the
/// preintegration noise. The bias uncertainty is not carried (the anchor is at most toa_wait_s plus one node
/// period, some 0.4 s, behind: the bias term is second order over that span).
///
/// Not thread-safe: one thread owns an ImuOdometry (pipeline::AsyncSequencer: the input thread).
#pragma once

#include <deque>
#include <optional>
#include <string>

#include "toa_imu_localization/backend/preintegration.h"
#include "toa_imu_localization/common/nav_state.h"
#include "toa_imu_localization/common/reject_counter.h"
#include "toa_imu_localization/estimation/stream_estimator.h"

namespace til {
namespace pipeline {

struct EstimatorParams;

struct ImuOdometryParams {
  backend::ImuNoiseParams imu;           ///< the graph's noise model
  double max_imu_gap_s = 0.1;            ///< a longer gap is integrated with the gap densities
  double gap_gyro_noise_density = 0.5;   ///< [rad/s/sqrt(Hz)]
  double gap_acc_noise_density = 1.0;    ///< [m/s^2/sqrt(Hz)]
  double buffer_s = 5.0;                 ///< IMU kept behind the newest sample for a re-anchoring [s]
  double reset_on_time_jump_s = 1.0;     ///< a stamp this far back clears the odometry (bag --loop) [s]
  /// offer(): at most one re-anchoring per this much IMU time [s]. Below the node period (0.1 s), so that at
  /// real-time rates each update re-anchors at the next sample; with an estimator far behind (anchors seconds
  /// old, each re-integrating seconds of samples) each sample's work stays bounded.
  double reanchor_min_s = 0.05;
  /// No output for a sample more than this much IMU time past its anchor, IMU gaps not counted (counted as
  /// stale()): the estimator is that far behind the input (a playback faster than it runs, a stalled machine),
  /// and the propagation's error is no longer what its covariance says (the bias is not carried). At real time the
  /// anchor is at most toa_wait_s plus one node period, some 0.4 s, behind [s].
  double max_horizon_s = 1.0;
  /// The estimator's settings (imu, max_imu_gap_s, imu_gap_*_noise_density).
  static ImuOdometryParams from(const EstimatorParams& p);
};

/// A state to propagate from: the estimator's newest node (or its initial state).
struct OdometryAnchor {
  NavState state;
  Mat9 cov = Mat9::Zero();  ///< [dtheta_body, dp_world, dv_world]
  bool has_cov = false;
};

/// The anchor of an estimator right after an update (or initialisation) at state x: x with the estimator's
/// poseVelocityCovariance() (has_cov false if it has none).
OdometryAnchor anchorOf(const StreamEstimator& est, const NavState& x);

struct OdometryOutput {
  NavState state;                        ///< at the sample's stamp
  Mat6 pose_cov = Mat6::Zero();          ///< [dtheta_body, dp_world]
  Mat3 vel_cov = Mat3::Zero();           ///< world frame
  bool has_cov = false;
  Vec3 gyro_radps = Vec3::Zero();        ///< the sample's angular rate, bias-corrected (body)
};

class ImuOdometry {
 public:
  explicit ImuOdometry(const ImuOdometryParams& p);
  /// One IMU sample (checked as the sequencer checks it: rejected samples are counted, nothing returned). Returns
  /// the anchor propagated to s.t_s, or nothing before the first anchor (or for a sample not after the anchor).
  std::optional<OdometryOutput> addImu(const ImuSample& s);
  /// Propagate from a from now on: the buffered samples after a.state.t_s are integrated again.
  void reanchor(const OdometryAnchor& a);
  /// The same at the next addImu() that is reanchor_min_s after the last re-anchoring (or at once without an
  /// anchor); a newer offer replaces one still waiting.
  void offer(const OdometryAnchor& a) { offered_ = a; }
  /// Forget the anchor (the estimator restarted or gave up): nothing is returned until the next anchor.
  void clear();
  bool anchored() const { return bool(anchor_); }
  const RejectCounter& rejected() const { return rejected_; }
  /// Samples given no output because their anchor was more than max_horizon_s behind.
  size_t stale() const { return stale_; }
  size_t buffered() const { return buf_.size(); }

 private:
  void integrate(const ImuSample& held, double t_from, double t_to);
  OdometryOutput output(const ImuSample& s) const;

  ImuOdometryParams p_;
  std::deque<ImuSample> buf_;  // from the last sample at or before the anchor on
  std::optional<OdometryAnchor> anchor_;
  backend::Preintegration pim_;
  double cursor_ = 0.0;        // integrated up to this time
  double gap_s_ = 0.0;         // of which IMU gaps (integrated with the gap densities)
  size_t stale_ = 0;
  std::optional<OdometryAnchor> offered_;
  double last_reanchor_t_ = -1e300;  // stamp of the sample at the last offered re-anchoring
  RejectCounter rejected_;
};

}  // namespace pipeline
}  // namespace til
