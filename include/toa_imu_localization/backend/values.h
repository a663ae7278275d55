/// @file values.h
/// @brief Variables of the factor graph, their keys, and their manifold retraction.
///
/// Tangent conventions (used by every factor Jacobian and by the solvers):
///  - Pose (R_world_body, p_body_in_world), dim 6, tangent [dtheta (body frame), dp (world frame)]:
///      R <- R * Exp(dtheta),   p <- p + dp.
///  - Vec3 (velocity in world [m/s], base station position in world [m]), dim 3: x <- x + dx.
///  - Bias (gyro [rad/s], accel [m/s^2]) as a 6-vector [b_g; b_a], dim 6: b <- b + db.
///  - Scalar (a range bias [m]), dim 1: x <- x + dx.
///  - Clock (receiver clock offset and drift as ranges: [c dt [m], c ddt/dt [m/s]]), dim 2: x <- x + dx.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "toa_imu_localization/common/incremental_hash_map.h"
#include "toa_imu_localization/common/types.h"

namespace til {
namespace backend {

/// A variable key: a character tag in the top byte and an index (like GTSAM's Symbol).
using Key = std::uint64_t;
inline constexpr Key symbol(char tag, std::uint64_t index) { return (Key(std::uint8_t(tag)) << 56) | index; }
inline constexpr char symbolTag(Key k) { return char(k >> 56); }
inline constexpr std::uint64_t symbolIndex(Key k) { return k & ((Key(1) << 56) - 1); }
inline constexpr Key X(std::uint64_t i) { return symbol('x', i); }  ///< pose of node i
inline constexpr Key V(std::uint64_t i) { return symbol('v', i); }  ///< velocity of node i
inline constexpr Key B(std::uint64_t i) { return symbol('b', i); }  ///< IMU bias of node i
inline constexpr Key L(std::uint64_t id) { return symbol('l', id); }  ///< base station position (by BS id)
/// Range bias of BS id at node i (random-walk / Gauss-Markov models; a constant bias has node 0 only). BS ids are
/// below kMaxBiasBsId.
inline constexpr std::uint64_t kMaxBiasBsId = std::uint64_t(1) << 20;
inline constexpr Key RB(std::uint64_t node, std::uint64_t bs_id) { return symbol('r', node * kMaxBiasBsId + bs_id); }
inline constexpr Key C(std::uint64_t i) { return symbol('c', i); }  ///< receiver clock of node i
inline constexpr Key F(std::uint64_t i) { return symbol('f', i); }  ///< floor height under the vehicle (one, i = 0)
std::string keyToString(Key k);

enum class VarKind : std::uint8_t { kPose, kVec3, kBias, kScalar, kClock };

/// One variable value. Pose uses R and x.head<3>() (= p); Vec3 uses x.head<3>(); Bias uses all of x.
struct Variable {
  VarKind kind = VarKind::kVec3;
  Mat3 R = Mat3::Identity();
  Vec6 x = Vec6::Zero();

  static Variable pose(const Mat3& R_world_body, const Vec3& p_body_in_world);
  static Variable vec3(const Vec3& v);
  static Variable bias(const Vec3& b_gyro, const Vec3& b_acc);
  static Variable scalar(double v);
  static Variable clock(double offset_m, double drift_mps);

  int dim() const {
    switch (kind) {
      case VarKind::kVec3: return 3;
      case VarKind::kScalar: return 1;
      case VarKind::kClock: return 2;
      default: return 6;
    }
  }
  /// x <- x (+) delta (see the file comment for each kind).
  void retract(const double* delta);
  /// The tangent vector d with other = this (+) d.
  VecX localCoordinates(const Variable& other) const;
};

/// A set of variable values by key (a smoother's linearisation point holds every variable of a flight: its map
/// grows without rehashing them all in one insert, common/incremental_hash_map.h).
class Values {
 public:
  bool exists(Key k) const { return map_.count(k) != 0; }
  /// Insert a new variable; throws std::invalid_argument if the key exists.
  void insert(Key k, const Variable& v);
  /// Insert or overwrite.
  void set(Key k, const Variable& v) { map_.set(k, v); }
  /// Remove k if present.
  void erase(Key k) { map_.erase(k); }
  /// Throws std::out_of_range naming the key when absent.
  const Variable& at(Key k) const;
  Variable& at(Key k);

  Pose3 pose(Key k) const;
  Vec3 vec3(Key k) const;
  Vec6 bias(Key k) const;
  double scalar(Key k) const { return at(k).x[0]; }

  size_t size() const { return map_.size(); }
  std::vector<Key> keys() const;
  /// Add all of other's variables (overwriting equal keys).
  void merge(const Values& other);
  auto begin() const { return map_.begin(); }
  auto end() const { return map_.end(); }

 private:
  IncrementalHashMap<Key, Variable> map_;
};

}  // namespace backend
}  // namespace til
