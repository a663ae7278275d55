/// @file environment.h
/// @brief The geometry of a scene for the LOS / NLOS state of each link: obstacles (walls, pillars, shelves,
/// machines) as vertical prisms, i.e. a 2D polygon in the x-y plane of the world frame extruded over a z interval
/// (an axis-aligned box is the special case with a rectangle). A link is NLOS when the straight segment from the BS
/// antenna to the receiver antenna crosses an obstacle (ray casting with mrpt::math polygons and segments).
///
/// Environment file (YAML, read with common/yaml_fields.h; unknown keys are errors):
/// @code
/// name: vicon_room
/// obstacles:
///   - {name: pillar, box_min_m: [-5.0, -4.0, 0.0], box_max_m: [-4.4, -3.4, 4.0], penetration_loss_db: 40}
///   - {name: shelf, polygon_m: [[1, 5], [3, 5], [3, 5.6], [1, 5.6]], z_range_m: [0, 2.5]}
/// @endcode
#pragma once

#include <string>
#include <vector>

#include "toa_imu_localization/common/types.h"

namespace til::radio {

struct Obstacle {
  std::string name;
  std::vector<Eigen::Vector2d> polygon;     ///< x-y vertices [m], >= 3, simple (no self-intersection), non-zero area
  double z_min_m = 0.0, z_max_m = 0.0;
  double penetration_loss_db = 30.0;  ///< loss of the direct path through it [dB], >= 0
  /// True if the point is inside (or on the boundary of) the prism.
  bool contains(const Vec3& p) const;
  /// True if the segment a-b crosses the prism.
  bool blocks(const Vec3& a, const Vec3& b) const;
};

struct Environment {
  std::string name;
  std::string file;  ///< the file it was read from (for messages)
  std::vector<Obstacle> obstacles;
  /// The obstacles that the segment a-b crosses (indices), empty when the link is LOS.
  std::vector<int> blocking(const Vec3& a, const Vec3& b) const;
  /// Sum of the penetration losses of the obstacles crossed by a-b [dB] (0 when LOS).
  double penetrationLossDb(const Vec3& a, const Vec3& b) const;
  bool empty() const { return obstacles.empty(); }
};

/// Problems of one obstacle (degenerate or self-intersecting polygon, empty z range, negative loss), each
/// prefixed by `where`.
std::vector<std::string> obstacleProblems(const Obstacle& o, const std::string& where);
/// Load an environment file; throws ConfigError listing every problem, each naming the file, line and obstacle.
Environment loadEnvironmentFile(const std::string& path);

}  // namespace til::radio
