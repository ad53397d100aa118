// Mesh slicing: crossing edges become loop points, triangles join them into segments, segments into loops.
#include "model/mesh_slice.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <unordered_map>

namespace hipnav::model {
namespace {

struct PlaneBasis {
  Eigen::Vector3d u, v;
  explicit PlaneBasis(const Eigen::Vector3d& n) : u(n.unitOrthogonal()), v(n.cross(u)) {}
  Eigen::Vector2d project(const Eigen::Vector3d& p) const { return {p.dot(u), p.dot(v)}; }
};

std::uint64_t edgeKey(int a, int b) {
  const auto lo = static_cast<std::uint64_t>(std::min(a, b)), hi = static_cast<std::uint64_t>(std::max(a, b));
  return lo << 32 | hi;
}

}  // namespace

std::vector<SliceLoop> sliceMesh(const TriangleMesh& mesh, const Eigen::Vector3d& point, const Eigen::Vector3d& normal_in) {
  const Eigen::Vector3d n = normal_in.normalized();
  std::vector<double> d(mesh.vertices.size());
  for (size_t i = 0; i < d.size(); ++i) d[i] = n.dot(mesh.vertices[i] - point);
  auto above = [&](int v) { return d[static_cast<size_t>(v)] >= 0; };
  // One point per crossing edge; each crossing triangle links its two crossing edges.
  std::unordered_map<std::uint64_t, int> point_of_edge;
  std::vector<Eigen::Vector3d> points;
  std::vector<std::vector<int>> links;
  auto crossing = [&](int a, int b) {
    const auto [it, inserted] = point_of_edge.try_emplace(edgeKey(a, b), static_cast<int>(points.size()));
    if (inserted) {
      const double t = d[static_cast<size_t>(a)] / (d[static_cast<size_t>(a)] - d[static_cast<size_t>(b)]);
      points.push_back(mesh.vertices[static_cast<size_t>(a)] +
                       t * (mesh.vertices[static_cast<size_t>(b)] - mesh.vertices[static_cast<size_t>(a)]));
      links.emplace_back();
    }
    return it->second;
  };
  for (const auto& tri : mesh.triangles) {
    int ends[2], found = 0;
    for (int e = 0; e < 3; ++e) {
      const int a = tri[e], b = tri[(e + 1) % 3];
      if (above(a) != above(b) && found < 2) ends[found++] = crossing(a, b);
    }
    if (found != 2) continue;
    links[static_cast<size_t>(ends[0])].push_back(ends[1]);
    links[static_cast<size_t>(ends[1])].push_back(ends[0]);
  }
  // Walk the loops: on a closed manifold every crossing point has exactly two neighbours.
  const PlaneBasis basis(n);
  std::vector<SliceLoop> loops;
  std::vector<bool> used(points.size(), false);
  for (size_t start = 0; start < points.size(); ++start) {
    if (used[start] || links[start].size() != 2) continue;
    SliceLoop loop;
    int previous = -1, current = static_cast<int>(start);
    bool closed = false;
    while (true) {
      used[static_cast<size_t>(current)] = true;
      loop.points.push_back(points[static_cast<size_t>(current)]);
      const auto& next = links[static_cast<size_t>(current)];
      if (next.size() != 2) break;
      const int step = next[0] != previous ? next[0] : next[1];
      previous = current;
      current = step;
      if (current == static_cast<int>(start)) {
        closed = true;
        break;
      }
      if (used[static_cast<size_t>(current)]) break;
    }
    if (!closed || loop.points.size() < 3) continue;
    // Shoelace in the plane, about the first point for precision.
    const Eigen::Vector2d origin = basis.project(loop.points.front());
    double area2 = 0;
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    for (size_t i = 0; i < loop.points.size(); ++i) {
      const Eigen::Vector2d p = basis.project(loop.points[i]) - origin;
      const Eigen::Vector2d q = basis.project(loop.points[(i + 1) % loop.points.size()]) - origin;
      const double cross = p.x() * q.y() - p.y() * q.x();
      area2 += cross;
      c += cross * (p + q);
    }
    if (std::abs(area2) < 1e-12) continue;
    c /= 3 * area2;
    loop.area_mm2 = std::abs(area2) / 2;
    const Eigen::Vector2d centroid2 = c + origin;
    loop.centroid = point + (centroid2.x() - basis.project(point).x()) * basis.u + (centroid2.y() - basis.project(point).y()) * basis.v;
    loops.push_back(std::move(loop));
  }
  return loops;
}

bool loopContains(const SliceLoop& loop, const Eigen::Vector3d& p, const Eigen::Vector3d& normal) {
  const PlaneBasis basis(normal.normalized());
  const Eigen::Vector2d q = basis.project(p);
  bool inside = false;
  for (size_t i = 0, j = loop.points.size() - 1; i < loop.points.size(); j = i++) {
    const Eigen::Vector2d a = basis.project(loop.points[i]), b = basis.project(loop.points[j]);
    if ((a.y() > q.y()) != (b.y() > q.y()) && q.x() < (b.x() - a.x()) * (q.y() - a.y()) / (b.y() - a.y()) + a.x())
      inside = !inside;
  }
  return inside;
}

double distanceToLoop(const SliceLoop& loop, const Eigen::Vector3d& p) {
  double best = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < loop.points.size(); ++i) {
    const Eigen::Vector3d& a = loop.points[i];
    const Eigen::Vector3d ab = loop.points[(i + 1) % loop.points.size()] - a;
    const double t = std::clamp(ab.dot(p - a) / std::max(ab.squaredNorm(), 1e-18), 0.0, 1.0);
    best = std::min(best, (a + t * ab - p).norm());
  }
  return best;
}

const SliceLoop* loopAround(const std::vector<SliceLoop>& loops, const Eigen::Vector3d& near, const Eigen::Vector3d& normal) {
  const SliceLoop* containing = nullptr;
  const SliceLoop* nearest = nullptr;
  double nearest_distance = std::numeric_limits<double>::infinity();
  for (const auto& loop : loops) {
    if (loopContains(loop, near, normal) && (!containing || loop.area_mm2 > containing->area_mm2)) containing = &loop;
    const double distance = (loop.centroid - near).norm();
    if (distance < nearest_distance) {
      nearest_distance = distance;
      nearest = &loop;
    }
  }
  return containing ? containing : nearest;
}

}  // namespace hipnav::model
