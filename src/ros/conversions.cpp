#include "toa_imu_localization/ros/conversions.h"

#include <cmath>
#include <cstdio>
#include <limits>

#include "toa_imu_localization/io/dataset_io.h"

namespace til {
namespace ros_layer {

ros::Time stampOf(double t_s) {
  ros::Time r;
  r.fromSec(t_s);
  return r;
}

double msSince(const ros::WallTime& t) { return (ros::WallTime::now() - t).toSec() * 1000.0; }

namespace {
const double kNaN = std::numeric_limits<double>::quiet_NaN();
double seconds(const ros::Time& t) { return toSeconds(t); }
StampedPose stamped(const ros::Time& t, const geometry_msgs::Quaternion& q, double x, double y, double z) {
  StampedPose p;
  p.t_s = seconds(t);
  p.q_world_body = Quat(q.w, q.x, q.y, q.z);  // not normalised here: the buffer checks and normalises
  p.p_body_in_world = Vec3(x, y, z);
  return p;
}
}  // namespace

double toSeconds(const ros::Time& t) { return nsToSeconds(int64_t(t.sec) * 1000000000LL + int64_t(t.nsec)); }

ImuSample fromMsg(const sensor_msgs::Imu& m) {
  ImuSample s;
  s.t_s = seconds(m.header.stamp);
  s.gyro_radps = Vec3(m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z);
  s.acc_mps2 = Vec3(m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z);
  return s;
}

sensor_msgs::Imu toImuMsg(const ImuSample& s, const std::string& frame_id) {
  sensor_msgs::Imu m;
  m.header.stamp.fromSec(s.t_s);
  m.header.frame_id = frame_id;
  m.orientation_covariance[0] = -1.0;  // no orientation (REP-145)
  m.angular_velocity.x = s.gyro_radps.x();
  m.angular_velocity.y = s.gyro_radps.y();
  m.angular_velocity.z = s.gyro_radps.z();
  m.linear_acceleration.x = s.acc_mps2.x();
  m.linear_acceleration.y = s.acc_mps2.y();
  m.linear_acceleration.z = s.acc_mps2.z();
  return m;
}

StampedPose fromMsg(const geometry_msgs::TransformStamped& m) {
  const auto& t = m.transform.translation;
  return stamped(m.header.stamp, m.transform.rotation, t.x, t.y, t.z);
}
StampedPose fromMsg(const geometry_msgs::PoseStamped& m) {
  const auto& p = m.pose.position;
  return stamped(m.header.stamp, m.pose.orientation, p.x, p.y, p.z);
}
StampedPose fromMsg(const nav_msgs::Odometry& m) {
  const auto& p = m.pose.pose.position;
  return stamped(m.header.stamp, m.pose.pose.orientation, p.x, p.y, p.z);
}

std::optional<HeightMeasurement> heightFromMsg(const sensor_msgs::Range& m, double sigma_m, std::string* why) {
  const double r = m.range;
  if (!std::isfinite(r) || !(r >= m.min_range) || !(r <= m.max_range)) {
    char b[160];
    std::snprintf(b, sizeof b, "range %g m outside the message's [%g, %g] m", r, double(m.min_range),
                  double(m.max_range));
    if (why) *why = b;
    return std::nullopt;
  }
  HeightMeasurement h;
  h.t_s = toSeconds(m.header.stamp);
  h.range_m = r;
  h.sigma_m = sigma_m;
  return h;
}

sensor_msgs::Range toRangeMsg(const HeightMeasurement& h, const std::string& frame_id, double min_range_m,
                              double max_range_m, double field_of_view_rad) {
  sensor_msgs::Range m;
  m.header.stamp.fromSec(h.t_s);
  m.header.frame_id = frame_id;
  m.radiation_type = sensor_msgs::Range::INFRARED;
  m.field_of_view = float(field_of_view_rad);
  m.min_range = float(min_range_m);
  m.max_range = float(max_range_m);
  m.range = float(h.range_m);
  return m;
}

geometry_msgs::TransformStamped toTransformMsg(const StampedPose& p, const std::string& frame, const std::string& child) {
  geometry_msgs::TransformStamped m;
  m.header.stamp.fromSec(p.t_s);
  m.header.frame_id = frame;
  m.child_frame_id = child;
  m.transform.translation.x = p.p_body_in_world.x();
  m.transform.translation.y = p.p_body_in_world.y();
  m.transform.translation.z = p.p_body_in_world.z();
  const Quat q = p.q_world_body.normalized();
  m.transform.rotation.w = q.w();
  m.transform.rotation.x = q.x();
  m.transform.rotation.y = q.y();
  m.transform.rotation.z = q.z();
  return m;
}

geometry_msgs::Pose toPoseMsg(const Pose3& p) {
  geometry_msgs::Pose m;
  m.position.x = p.p_body_in_world.x();
  m.position.y = p.p_body_in_world.y();
  m.position.z = p.p_body_in_world.z();
  const Quat q = Quat(p.R_world_body).normalized();
  m.orientation.w = q.w();
  m.orientation.x = q.x();
  m.orientation.y = q.y();
  m.orientation.z = q.z();
  return m;
}

toa_imu_localization::ToaRange toMsg(const RangeMeasurement& r, const Vec3& bs, bool with_truth) {
  toa_imu_localization::ToaRange m;
  m.bs_id = r.bs_id < 0 ? 0 : uint32_t(r.bs_id);
  m.range_m = r.detected ? r.range_m : kNaN;
  m.sigma_m = r.sigma_m;
  m.quality = r.quality;
  m.detected = r.detected;
  m.bs_position.x = bs.x();
  m.bs_position.y = bs.y();
  m.bs_position.z = bs.z();
  m.true_range_m = with_truth ? r.true_range_m : kNaN;
  m.error_m = with_truth && r.detected ? r.range_m - r.true_range_m : kNaN;
  m.type = static_cast<uint8_t>(r.type);
  m.ref_bs_id = r.ref_bs_id < 0 ? 0 : uint32_t(r.ref_bs_id);
  m.snr_db = kNaN;
  m.rsrp_dbm = kNaN;
  m.first_is_strongest = false;
  m.los = false;
  m.first_path_excess_m = kNaN;
  m.rx_clock_offset_ns = kNaN;
  m.bs_clock_offset_ns = kNaN;
  return m;
}

toa_imu_localization::ToaRange toMsg(const radio::ToaDiagnostics& d, const Vec3& bs, bool with_truth) {
  toa_imu_localization::ToaRange m = toMsg(d.meas, bs, with_truth);
  m.snr_db = d.meas.detected ? d.path_snr_db : kNaN;
  m.rsrp_dbm = d.rsrp_dbm;
  m.first_is_strongest = d.meas.detected && d.detection.first_is_strongest;
  if (with_truth) {
    m.los = d.los;
    m.first_path_excess_m = d.first_path_excess_m;
    m.rx_clock_offset_ns = d.rx_clock_offset_ns;
    m.bs_clock_offset_ns = d.bs_clock_offset_ns;
  }
  return m;
}

std::vector<RangeMeasurement> fromMsg(const toa_imu_localization::ToaRangeArray& m) {
  std::vector<RangeMeasurement> out;
  const double t = seconds(m.header.stamp);
  for (const auto& x : m.ranges) {
    RangeMeasurement r;
    r.t_s = t;
    r.bs_id = int(x.bs_id);
    r.range_m = x.range_m;
    r.sigma_m = x.sigma_m;
    r.true_range_m = x.true_range_m;
    r.detected = x.detected;
    if (x.type <= static_cast<uint8_t>(MeasurementType::kRtt)) r.type = static_cast<MeasurementType>(x.type);
    r.ref_bs_id = int(x.ref_bs_id);
    r.quality = x.quality;
    // The LOS truth where the message carries the truth fields (/toa_truth: first_path_excess_m is set; NaN on
    // /toa, where los is false without meaning). A TDOA's report has its own link's state only: left unknown.
    if (std::isfinite(x.first_path_excess_m) && r.type != MeasurementType::kTdoa)
      r.los_truth = x.los ? LosTruth::kLos : LosTruth::kNlos;
    out.push_back(r);
  }
  return out;
}

void toRosPoseCovariance(const MatX& c, const Mat3& R, boost::array<double, 36>* out) {
  out->fill(0.0);
  if (c.rows() != 6 || c.cols() != 6 || !c.allFinite()) {
    (*out)[0] = -1.0;  // unknown
    return;
  }
  // [dp_world; dtheta_world] = J [dtheta_body; dp_world], J = [[0, I], [R, 0]].
  Mat6 J = Mat6::Zero();
  J.block<3, 3>(0, 3) = Mat3::Identity();
  J.block<3, 3>(3, 0) = R;
  const Mat6 C = J * c * J.transpose();
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) (*out)[6 * i + j] = C(i, j);
}

Mat3 positionCovariance(const MatX& c) {
  if (c.rows() != 6 || c.cols() != 6) return Mat3::Constant(std::numeric_limits<double>::quiet_NaN());
  return c.block<3, 3>(3, 3);
}

}  // namespace ros_layer
}  // namespace til
