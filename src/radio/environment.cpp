// Scene geometry for the LOS / NLOS state: obstacle prisms, ray casting with mrpt::math (environment.h).
#include "toa_imu_localization/radio/environment.h"

#include <mrpt/math/TObject2D.h>
#include <mrpt/math/TPolygon2D.h>
#include <mrpt/math/TSegment2D.h>
#include <mrpt/math/geometry.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "toa_imu_localization/common/yaml_fields.h"

namespace til::radio {

namespace {

mrpt::math::TPolygon2D toMrpt(const std::vector<Eigen::Vector2d>& v) {
  mrpt::math::TPolygon2D p;
  for (const auto& q : v) p.emplace_back(q.x(), q.y());
  return p;
}

double signedArea(const std::vector<Eigen::Vector2d>& v) {
  double a = 0.0;
  for (size_t i = 0; i < v.size(); ++i) {
    const auto& p = v[i];
    const auto& q = v[(i + 1) % v.size()];
    a += p.x() * q.y() - q.x() * p.y();
  }
  return 0.5 * a;
}

std::string fmt(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

}  // namespace

bool Obstacle::contains(const Vec3& p) const {
  if (p.z() < z_min_m || p.z() > z_max_m) return false;
  const auto poly = toMrpt(polygon);
  return poly.contains(mrpt::math::TPoint2D(p.x(), p.y()));
}

bool Obstacle::blocks(const Vec3& a, const Vec3& b) const {
  // Clip the segment to the slab z_min <= z <= z_max, then test the clipped part against the polygon in 2D.
  double t0 = 0.0, t1 = 1.0;
  const double dz = b.z() - a.z();
  if (std::abs(dz) < 1e-12) {
    if (a.z() < z_min_m || a.z() > z_max_m) return false;
  } else {
    double ta = (z_min_m - a.z()) / dz, tb = (z_max_m - a.z()) / dz;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  const Vec3 p0 = a + t0 * (b - a), p1 = a + t1 * (b - a);
  const auto poly = toMrpt(polygon);
  const mrpt::math::TPoint2D q0(p0.x(), p0.y()), q1(p1.x(), p1.y());
  if (poly.contains(q0) || poly.contains(q1)) return true;
  if ((q1 - q0).norm() < 1e-12) return false;
  const mrpt::math::TSegment2D seg(q0, q1);
  mrpt::math::TObject2D hit;
  for (size_t i = 0; i < poly.size(); ++i)
    if (mrpt::math::intersect(seg, mrpt::math::TSegment2D(poly[i], poly[(i + 1) % poly.size()]), hit)) return true;
  return false;
}

std::vector<int> Environment::blocking(const Vec3& a, const Vec3& b) const {
  std::vector<int> out;
  for (size_t i = 0; i < obstacles.size(); ++i)
    if (obstacles[i].blocks(a, b)) out.push_back(static_cast<int>(i));
  return out;
}

double Environment::penetrationLossDb(const Vec3& a, const Vec3& b) const {
  double l = 0.0;
  for (int i : blocking(a, b)) l += obstacles[i].penetration_loss_db;
  return l;
}

std::vector<std::string> obstacleProblems(const Obstacle& o, const std::string& where) {
  std::vector<std::string> p;
  const size_t n = o.polygon.size();
  if (n < 3) p.push_back(where + ": polygon has " + std::to_string(n) + " vertices (at least 3 needed)");
  bool finite = true;
  for (const auto& v : o.polygon) finite = finite && v.allFinite();
  if (!finite) p.push_back(where + ": polygon vertex is not finite");
  if (n >= 3 && finite) {
    const double area = std::abs(signedArea(o.polygon));
    if (!(area > 1e-6)) p.push_back(where + ": degenerate polygon (area " + fmt(area) + " m^2)");
    // Self-intersection: two non-adjacent edges that meet.
    const auto poly = toMrpt(o.polygon);
    mrpt::math::TObject2D hit;
    for (size_t i = 0; i < n && area > 1e-6; ++i)
      for (size_t j = i + 2; j < n; ++j) {
        if (i == 0 && j == n - 1) continue;  // adjacent through the closing edge
        if (mrpt::math::intersect(mrpt::math::TSegment2D(poly[i], poly[(i + 1) % n]),
                                  mrpt::math::TSegment2D(poly[j], poly[(j + 1) % n]), hit)) {
          p.push_back(where + ": self-intersecting polygon (edges " + std::to_string(i) + " and " +
                      std::to_string(j) + " cross)");
          i = n;
          break;
        }
      }
  }
  if (!(std::isfinite(o.z_min_m) && std::isfinite(o.z_max_m) && o.z_max_m > o.z_min_m))
    p.push_back(where + ": empty z range [" + fmt(o.z_min_m) + ", " + fmt(o.z_max_m) + "] m");
  if (!(o.penetration_loss_db >= 0.0 && std::isfinite(o.penetration_loss_db)))
    p.push_back(where + ": penetration_loss_db = " + fmt(o.penetration_loss_db) + ": must be finite and >= 0 dB");
  return p;
}

Environment loadEnvironmentFile(const std::string& path) {
  YamlFields y(loadYamlFile(path), path);
  Environment env;
  env.file = path;
  y.get("name", env.name);
  std::vector<std::string> problems;
  const YAML::Node obs = y.node("obstacles");
  if (!obs) y.problem("obstacles", "missing (a list of obstacles)");
  else if (!obs.IsSequence()) y.problem("obstacles", "must be a list");
  else {
    for (size_t i = 0; i < obs.size(); ++i) {
      Obstacle o;
      o.name = "#" + std::to_string(i + 1);
      if (obs[i].IsMap() && obs[i]["name"]) o.name = obs[i]["name"].as<std::string>("#" + std::to_string(i + 1));
      const std::string where = "obstacle #" + std::to_string(i + 1) + " (" + o.name + ")";
      YamlFields f(obs[i], path, where);
      std::string nm;
      f.get("name", nm);
      f.get("penetration_loss_db", o.penetration_loss_db);
      const bool is_box = f.has("box_min_m") || f.has("box_max_m");
      const bool is_poly = f.has("polygon_m") || f.has("z_range_m");
      if (is_box == is_poly) {
        f.problem("needs either box_min_m + box_max_m or polygon_m + z_range_m");
      } else if (is_box) {
        std::vector<double> lo, hi;
        f.get("box_min_m", lo);
        f.get("box_max_m", hi);
        if (lo.size() != 3 || hi.size() != 3) {
          f.problem("box_min_m / box_max_m must both be [x, y, z]");
        } else {
          for (int k = 0; k < 3; ++k)
            if (!(hi[k] > lo[k]))
              f.problem(std::string("box_max_m") , "coordinate " + std::to_string(k) + " = " + fmt(hi[k]) +
                                                       " not above box_min_m's " + fmt(lo[k]) + ": degenerate box");
          o.polygon = {{lo[0], lo[1]}, {hi[0], lo[1]}, {hi[0], hi[1]}, {lo[0], hi[1]}};
          o.z_min_m = lo[2];
          o.z_max_m = hi[2];
        }
      } else {
        const YAML::Node pn = f.node("polygon_m");
        std::vector<double> zr;
        f.get("z_range_m", zr);
        if (zr.size() != 2) f.problem("z_range_m", "must be [z_min, z_max]");
        else o.z_min_m = zr[0], o.z_max_m = zr[1];
        if (!pn || !pn.IsSequence()) {
          f.problem("polygon_m", "must be a list of [x, y] vertices");
        } else {
          for (const auto& v : pn) {
            std::vector<double> xy;
            try {
              xy = v.as<std::vector<double>>();
            } catch (const std::exception&) {
            }
            if (xy.size() != 2) {
              f.problem("polygon_m", "vertex is not [x, y]");
              o.polygon.clear();
              break;
            }
            o.polygon.emplace_back(xy[0], xy[1]);
          }
        }
      }
      for (const auto& s : f.problems()) problems.push_back(s);
      if (f.problems().empty())
        for (const auto& s : obstacleProblems(o, f.location())) problems.push_back(s);
      env.obstacles.push_back(o);
    }
  }
  std::vector<std::string> all = y.problems();
  all.insert(all.end(), problems.begin(), problems.end());
  throwIfProblems("invalid environment file " + path, all);
  return env;
}

}  // namespace til::radio
