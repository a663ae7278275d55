/// @file visualization.h
/// @brief RViz markers: base stations with labels, range rays coloured by normalised residual, and the position
///        covariance ellipsoid.
#pragma once

#include <visualization_msgs/MarkerArray.h>

#include <vector>

#include "toa_imu_localization/common/types.h"

namespace til {
namespace ros_layer {

/// A range as shown: the BS it comes from and its residual r = range - ||p_antenna - p_bs|| over its sigma.
struct RangeRay {
  Vec3 p_bs = Vec3::Zero();
  double normalized_residual = 0.0;
  /// How the estimator treated it (from its innovations): kUnknown colours by residual; used green, down-weighted
  /// by the robust kernel yellow, rejected by the innovation gate red.
  enum class Use { kUnknown, kUsed, kDownweighted, kRejected } use = Use::kUnknown;
};

/// Colour of a ray: green at 0, yellow at 1.5 sigma, red from 3 sigma on. Returns r, g, b in [0, 1].
Vec3 residualColour(double normalized_residual);

visualization_msgs::MarkerArray baseStationMarkers(const std::vector<BaseStation>& bss, const std::string& frame,
                                                   const ros::Time& stamp);
visualization_msgs::Marker rangeRayMarker(const Vec3& p_antenna, const std::vector<RangeRay>& rays,
                                          const std::string& frame, const ros::Time& stamp);
/// A status text (e.g. "integrity: degraded") above p, coloured green / yellow / red by level 0 / 1 / 2.
visualization_msgs::Marker statusTextMarker(const Vec3& p, const std::string& text, int level, const std::string& frame,
                                            const ros::Time& stamp);
/// Ellipsoid of sigma_scale sigmas of a 3x3 position covariance at p (a sphere marker scaled and rotated along
/// the eigenvectors). An invalid covariance gives a DELETE action.
visualization_msgs::Marker covarianceMarker(const Vec3& p, const Mat3& cov, double sigma_scale,
                                            const std::string& frame, const ros::Time& stamp);

}  // namespace ros_layer
}  // namespace til
