#include "toa_imu_localization/backend/values.h"

#include <stdexcept>

#include "toa_imu_localization/common/so3.h"

namespace til {
namespace backend {

std::string keyToString(Key k) {
  const char tag = symbolTag(k);
  if (tag >= 'a' && tag <= 'z') return std::string(1, tag) + std::to_string(symbolIndex(k));
  return std::to_string(k);
}

Variable Variable::pose(const Mat3& R_world_body, const Vec3& p_body_in_world) {
  Variable v;
  v.kind = VarKind::kPose;
  v.R = R_world_body;
  v.x.head<3>() = p_body_in_world;
  return v;
}

Variable Variable::vec3(const Vec3& p) {
  Variable v;
  v.kind = VarKind::kVec3;
  v.x.head<3>() = p;
  return v;
}

Variable Variable::bias(const Vec3& b_gyro, const Vec3& b_acc) {
  Variable v;
  v.kind = VarKind::kBias;
  v.x << b_gyro, b_acc;
  return v;
}

Variable Variable::scalar(double value) {
  Variable v;
  v.kind = VarKind::kScalar;
  v.x[0] = value;
  return v;
}

Variable Variable::clock(double offset_m, double drift_mps) {
  Variable v;
  v.kind = VarKind::kClock;
  v.x[0] = offset_m;
  v.x[1] = drift_mps;
  return v;
}

void Variable::retract(const double* d) {
  switch (kind) {
    case VarKind::kPose:
      R = R * so3::Exp(Vec3(d[0], d[1], d[2]));
      x.head<3>() += Vec3(d[3], d[4], d[5]);
      break;
    case VarKind::kVec3:
      x.head<3>() += Vec3(d[0], d[1], d[2]);
      break;
    case VarKind::kBias:
      for (int i = 0; i < 6; ++i) x[i] += d[i];
      break;
    case VarKind::kScalar:
      x[0] += d[0];
      break;
    case VarKind::kClock:
      x[0] += d[0];
      x[1] += d[1];
      break;
  }
}

VecX Variable::localCoordinates(const Variable& o) const {
  VecX d(dim());
  switch (kind) {
    case VarKind::kPose:
      d.head<3>() = so3::Log(R.transpose() * o.R);
      d.tail<3>() = o.x.head<3>() - x.head<3>();
      break;
    case VarKind::kVec3:
      d = o.x.head<3>() - x.head<3>();
      break;
    case VarKind::kBias:
      d = o.x - x;
      break;
    case VarKind::kScalar:
    case VarKind::kClock:
      d = (o.x - x).head(dim());
      break;
  }
  return d;
}

void Values::insert(Key k, const Variable& v) {
  if (!map_.emplace(k, v)) throw std::invalid_argument("Values::insert: key " + keyToString(k) + " exists");
}

const Variable& Values::at(Key k) const {
  const Variable* v = map_.find(k);
  if (!v) throw std::out_of_range("Values: no variable " + keyToString(k));
  return *v;
}

Variable& Values::at(Key k) {
  Variable* v = map_.find(k);
  if (!v) throw std::out_of_range("Values: no variable " + keyToString(k));
  return *v;
}

Pose3 Values::pose(Key k) const {
  const Variable& v = at(k);
  return Pose3{v.R, v.x.head<3>()};
}
Vec3 Values::vec3(Key k) const { return at(k).x.head<3>(); }
Vec6 Values::bias(Key k) const { return at(k).x; }

std::vector<Key> Values::keys() const {
  std::vector<Key> out;
  out.reserve(map_.size());
  for (const auto& kv : map_) out.push_back(kv.first);
  return out;
}

void Values::merge(const Values& other) {
  for (const auto& kv : other.map_) map_.set(kv.first, kv.second);
}

}  // namespace backend
}  // namespace til
