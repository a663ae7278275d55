/// @file ground_truth_buffer.h
/// @brief A streaming ground-truth buffer (ROS-free) for the nodes that turn a live ground-truth stream into what
///        the offline pipeline computes from a whole trajectory: receiver states on a TOA epoch grid (the same
///        interpolation as radio::sampleTrajectory), the initial navigation state (pose interpolated at t0,
///        velocity from differencing ground truth as offline_run does), and the Vicon marker <-> body extrinsic.
///
/// Extrinsic convention (EuRoC vicon0/sensor.yaml): T_BS maps marker ("sensor") coordinates into body (IMU)
/// coordinates, p_body = T_BS p_marker, so the marker pose the official bag carries is
///   T_world_marker = T_world_body * T_BS       and back   T_world_body = T_world_marker * T_BS^-1.
#pragma once

#include <deque>
#include <optional>
#include <vector>

#include "toa_imu_localization/common/types.h"
#include "toa_imu_localization/common/nav_state.h"

namespace til {
namespace pipeline {

/// No TOA epoch is generated between ground-truth poses further apart than this (offline ranges and the generator
/// node's max_gt_gap_s default) [s].
constexpr double kMaxGtGapS = 0.05;

/// Rigid transform from a row-major 4x4 matrix (16 values, as in a Kalibr/EuRoC sensor.yaml). The rotation is
/// projected onto SO(3) (the file's 5-digit rounding leaves it slightly non-orthonormal). Returns nullopt if the
/// input does not have 16 finite values, the last row is not (0 0 0 1) or the rotation is far from a rotation.
std::optional<Pose3> poseFromRowMajor4x4(const std::vector<double>& m);
/// a * b (p = R_a p_b + p_a).
Pose3 compose(const Pose3& a, const Pose3& b);
Pose3 inverse(const Pose3& a);
/// StampedPose <-> Pose3.
Pose3 toPose3(const StampedPose& s);
StampedPose toStamped(double t_s, const Pose3& p);
/// Body pose from a Vicon marker pose and T_BS (see the file comment); markerFromBody is its exact inverse.
StampedPose bodyFromMarker(const StampedPose& marker, const Pose3& T_BS);
StampedPose markerFromBody(const StampedPose& body, const Pose3& T_BS);
/// T_BS of EuRoC's vicon0/sensor.yaml (row-major 4x4; p_body = T_BS p_marker).
std::vector<double> eurocViconTBS();
/// A body pose as the nodes receive it from a bag written by scripts/euroc_to_bag: turned into the Vicon marker pose
/// (normalised quaternion, as the message carries it), then back to the body pose with T_BS, bit for bit the
/// arithmetic of the writer and of ros_layer::GroundTruthInput (a 1e-12 m round trip that the offline runner also
/// applies, so that it computes with the very numbers the nodes see).
StampedPose viaViconMarker(const StampedPose& body, const Pose3& T_BS);

/// Ground-truth poses in time order, pruned from the front.
/// Velocity at t0 [m/s] from a least-squares quadratic fit p(t) = c0 + c1 (t - t0) + c2 (t - t0)^2 of the
/// ground-truth positions stamped in [t0, t0 + window_s] (differencing the ground truth, as the reference paper,
/// with the Vicon jitter averaged out). Zero when fewer than 3 samples fall in the window.
template <typename PoseRange>
Vec3 velocityFromGroundTruth(const PoseRange& gt, double t0, double window_s = 0.2);
Vec3 fitVelocity(const std::vector<std::pair<double, Vec3>>& t_rel_and_position);

template <typename PoseRange>
Vec3 velocityFromGroundTruth(const PoseRange& gt, double t0, double window_s) {
  std::vector<std::pair<double, Vec3>> pts;
  for (const auto& s : gt)
    if (s.t_s >= t0 - 1e-9 && s.t_s <= t0 + window_s) pts.push_back({s.t_s - t0, s.p_body_in_world});
  return fitVelocity(pts);
}

class GroundTruthBuffer {
 public:
  /// Appends; returns false (and stores nothing) if the stamp is not after the newest or a field is not finite.
  bool add(const StampedPose& p);
  void clear() { buf_.clear(); }
  bool empty() const { return buf_.empty(); }
  size_t size() const { return buf_.size(); }
  const StampedPose& front() const { return buf_.front(); }
  const StampedPose& back() const { return buf_.back(); }
  /// Drop poses older than t_s, keeping the last one before it (interpolation still works at t_s).
  void pruneBefore(double t_s);

  /// Receiver (antenna) state at t exactly as radio::sampleTrajectory computes it: the segment [j, j+1] with
  /// gt[j].t <= t < gt[j+1].t, position interpolated linearly, velocity = segment difference. nullopt until a pose
  /// strictly after t is buffered, or if t is before the first pose or the segment is longer than max_gap_s.
  std::optional<ReceiverState> receiverAt(double t_s, const Vec3& antenna_in_body = Vec3::Zero(),
                                          double max_gap_s = 0.05) const;
  /// Pose at t (linear position, slerp rotation); nullopt outside the buffered span or across a gap > max_gap_s.
  std::optional<Pose3> poseAt(double t_s, double max_gap_s = 0.05) const;
  /// The paper's initial state at t0: pose interpolated at t0, velocity from a least-squares quadratic fit of the
  /// positions over [t0, t0 + fit_window_s] (what offline_run does at the first ground-truth stamp). nullopt until
  /// the buffer reaches t0 + fit_window_s.
  std::optional<NavState> initialStateAt(double t0_s, double fit_window_s = 0.2) const;

 private:
  std::deque<StampedPose> buf_;
};

}  // namespace pipeline
}  // namespace til
