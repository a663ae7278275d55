#include "toa_imu_localization/ros/visualization.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

namespace til {
namespace ros_layer {

Vec3 residualColour(double nr) {
  const double a = std::isfinite(nr) ? std::clamp(std::abs(nr) / 3.0, 0.0, 1.0) : 1.0;
  // green -> yellow -> red
  return a < 0.5 ? Vec3(2.0 * a, 1.0, 0.0) : Vec3(1.0, 2.0 * (1.0 - a), 0.0);
}

namespace {
visualization_msgs::Marker base(const std::string& frame, const ros::Time& stamp, const std::string& ns, int id, int type) {
  visualization_msgs::Marker m;
  m.header.frame_id = frame;
  m.header.stamp = stamp;
  m.ns = ns;
  m.id = id;
  m.type = type;
  m.action = visualization_msgs::Marker::ADD;
  m.pose.orientation.w = 1.0;
  m.color.a = 1.0;
  return m;
}
}  // namespace

visualization_msgs::MarkerArray baseStationMarkers(const std::vector<BaseStation>& bss, const std::string& frame,
                                                   const ros::Time& stamp) {
  visualization_msgs::MarkerArray out;
  for (const auto& b : bss) {
    auto s = base(frame, stamp, "base_stations", b.id, visualization_msgs::Marker::CUBE);
    s.pose.position.x = b.p_in_world.x();
    s.pose.position.y = b.p_in_world.y();
    s.pose.position.z = b.p_in_world.z();
    s.scale.x = s.scale.y = s.scale.z = 0.8;
    s.color.r = 0.2f, s.color.g = 0.4f, s.color.b = 1.0f;
    out.markers.push_back(s);
    auto t = base(frame, stamp, "base_station_labels", b.id, visualization_msgs::Marker::TEXT_VIEW_FACING);
    t.pose.position = s.pose.position;
    t.pose.position.z += 1.0;
    t.scale.z = 1.0;
    t.color.r = t.color.g = t.color.b = 1.0f;
    t.text = "BS" + std::to_string(b.id);
    out.markers.push_back(t);
  }
  return out;
}

visualization_msgs::Marker rangeRayMarker(const Vec3& p, const std::vector<RangeRay>& rays, const std::string& frame,
                                          const ros::Time& stamp) {
  auto m = base(frame, stamp, "range_rays", 0, visualization_msgs::Marker::LINE_LIST);
  m.scale.x = 0.05;
  for (const auto& r : rays) {
    geometry_msgs::Point a, b;
    a.x = p.x(), a.y = p.y(), a.z = p.z();
    b.x = r.p_bs.x(), b.y = r.p_bs.y(), b.z = r.p_bs.z();
    const Vec3 c = r.use == RangeRay::Use::kUsed           ? Vec3(0.0, 1.0, 0.0)
                   : r.use == RangeRay::Use::kDownweighted ? Vec3(1.0, 1.0, 0.0)
                   : r.use == RangeRay::Use::kRejected     ? Vec3(1.0, 0.0, 0.0)
                                                           : residualColour(r.normalized_residual);
    std_msgs::ColorRGBA col;
    col.r = float(c.x()), col.g = float(c.y()), col.b = float(c.z()), col.a = 0.9f;
    m.points.push_back(a);
    m.points.push_back(b);
    m.colors.push_back(col);
    m.colors.push_back(col);
  }
  if (rays.empty()) m.action = visualization_msgs::Marker::DELETE;
  return m;
}

visualization_msgs::Marker statusTextMarker(const Vec3& p, const std::string& text, int level, const std::string& frame,
                                            const ros::Time& stamp) {
  auto m = base(frame, stamp, "status", 0, visualization_msgs::Marker::TEXT_VIEW_FACING);
  m.pose.position.x = p.x(), m.pose.position.y = p.y(), m.pose.position.z = p.z() + 0.5;
  m.pose.orientation.w = 1.0;
  m.scale.z = 0.3;  // text height [m]
  m.color.r = level >= 1 ? 1.0f : 0.0f;
  m.color.g = level <= 1 ? 1.0f : 0.0f;
  m.color.b = 0.0f;
  m.color.a = 1.0f;
  m.text = text;
  return m;
}

visualization_msgs::Marker covarianceMarker(const Vec3& p, const Mat3& cov, double k, const std::string& frame,
                                            const ros::Time& stamp) {
  auto m = base(frame, stamp, "covariance", 0, visualization_msgs::Marker::SPHERE);
  const Mat3 C = 0.5 * (cov + cov.transpose());
  if (!C.allFinite()) {
    m.action = visualization_msgs::Marker::DELETE;
    return m;
  }
  Eigen::SelfAdjointEigenSolver<Mat3> es(C);
  Mat3 V = es.eigenvectors();
  if (V.determinant() < 0) V.col(2) = -V.col(2);
  const Vec3 ev = es.eigenvalues().cwiseMax(1e-12);
  const Quat q(V);
  m.pose.position.x = p.x(), m.pose.position.y = p.y(), m.pose.position.z = p.z();
  m.pose.orientation.w = q.w(), m.pose.orientation.x = q.x(), m.pose.orientation.y = q.y(), m.pose.orientation.z = q.z();
  // Keep it visible when the estimate is very certain.
  m.scale.x = std::max(2.0 * k * std::sqrt(ev.x()), 0.02);
  m.scale.y = std::max(2.0 * k * std::sqrt(ev.y()), 0.02);
  m.scale.z = std::max(2.0 * k * std::sqrt(ev.z()), 0.02);
  m.color.r = 1.0f, m.color.g = 0.3f, m.color.b = 1.0f, m.color.a = 0.5f;
  return m;
}

}  // namespace ros_layer
}  // namespace til
