/// @file range_geometry.h
/// @brief How the station geometry turns range errors into position errors (no ROS): the dilution of precision
///        and the position offset that a constant error per station causes in a least-squares range fix.
///
/// Linearised range model at a point p: r_i = |p - b_i| + e_i, so dr = H dp + e with H's rows the unit vectors
/// u_i = (p - b_i) / |p - b_i|. The weighted least-squares fix moves by dp = (H^T W H)^-1 H^T W e, W = diag(1 /
/// sigma_i^2) (e.g. Kaplan & Hegarty, *Understanding GPS/GNSS*, 3rd ed., Sec. 11.2, without the clock column).
/// With equal sigmas, DOP_axis = sqrt([(H^T H)^-1]_aa).
#pragma once

#include <optional>
#include <vector>

#include "toa_imu_localization/common/types.h"

namespace til {
namespace eval {

struct RangeGeometry {
  Vec3 dop = Vec3::Constant(NAN);     ///< per-axis DOP with unit sigmas (x, y, z) [-]
  Vec3 offset_m = Vec3::Constant(NAN);  ///< dp for the given errors [m]
};

/// stations: positions b_i; errors_m: e_i (e.g. the mean range error per station); sigmas_m: sigma_i (> 0, or
/// empty for all equal). Returns nothing when the geometry does not fix a 3-D position (fewer than 3 stations, a
/// station at p, or H^T W H singular to 1e-12 relative) or the sizes differ.
std::optional<RangeGeometry> rangeGeometry(const Vec3& p, const std::vector<Vec3>& stations,
                                           const std::vector<double>& errors_m,
                                           const std::vector<double>& sigmas_m = {});

}  // namespace eval
}  // namespace til
