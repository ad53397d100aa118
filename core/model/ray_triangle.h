// Ray-triangle intersection (Moller-Trumbore): the simulator's occlusion cone and the planner's entry point.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <optional>

namespace hipnav::model {

// The parameter t of origin + t * direction where the ray meets triangle (a, b, c), from either side; nothing
// when it misses or runs parallel to the triangle's plane.
inline std::optional<double> rayTriangle(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                                         const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a;
  const Eigen::Vector3d pv = direction.cross(ac);
  const double det = ab.dot(pv);
  if (std::abs(det) < 1e-12) return std::nullopt;
  const Eigen::Vector3d tv = origin - a;
  const double u = tv.dot(pv) / det;
  if (u < 0 || u > 1) return std::nullopt;
  const Eigen::Vector3d qv = tv.cross(ab);
  const double v = direction.dot(qv) / det;
  if (v < 0 || u + v > 1) return std::nullopt;
  return ac.dot(qv) / det;
}

}  // namespace hipnav::model
