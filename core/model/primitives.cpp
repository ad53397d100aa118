#include "model/primitives.h"

#include <cmath>

namespace hipnav::model {

TriangleMesh makeBox(const Eigen::Vector3d& size, const Eigen::Vector3d& centre) {
  TriangleMesh mesh;
  for (int i = 0; i < 8; ++i)
    mesh.vertices.push_back(centre + 0.5 * Eigen::Vector3d((i & 1) ? size.x() : -size.x(), (i & 2) ? size.y() : -size.y(),
                                                           (i & 4) ? size.z() : -size.z()));
  // Two triangles per face, counter-clockwise seen from outside.
  const int faces[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : faces) {
    mesh.triangles.push_back({f[0], f[1], f[2]});
    mesh.triangles.push_back({f[0], f[2], f[3]});
  }
  return mesh;
}

TriangleMesh makeCylinder(double radius, double z0, double z1, int segments) {
  TriangleMesh mesh;
  constexpr double kPi = 3.14159265358979323846;
  for (int i = 0; i < segments; ++i) {
    const double a = 2 * kPi * i / segments;
    mesh.vertices.emplace_back(radius * std::cos(a), radius * std::sin(a), z0);
    mesh.vertices.emplace_back(radius * std::cos(a), radius * std::sin(a), z1);
  }
  const int bottom = static_cast<int>(mesh.vertices.size());
  mesh.vertices.emplace_back(0, 0, z0);
  mesh.vertices.emplace_back(0, 0, z1);
  for (int i = 0; i < segments; ++i) {
    const int j = (i + 1) % segments;
    mesh.triangles.push_back({2 * i, 2 * j, 2 * j + 1});
    mesh.triangles.push_back({2 * i, 2 * j + 1, 2 * i + 1});
    mesh.triangles.push_back({bottom, 2 * j, 2 * i});
    mesh.triangles.push_back({bottom + 1, 2 * i + 1, 2 * j + 1});
  }
  return mesh;
}

TriangleMesh makeSphere(double radius, int rings, int segments) {
  TriangleMesh mesh;
  constexpr double kPi = 3.14159265358979323846;
  mesh.vertices.emplace_back(0, 0, radius);
  for (int i = 1; i < rings; ++i) {
    const double polar = kPi * i / rings;
    for (int j = 0; j < segments; ++j) {
      const double a = 2 * kPi * j / segments;
      mesh.vertices.emplace_back(radius * std::sin(polar) * std::cos(a), radius * std::sin(polar) * std::sin(a),
                                 radius * std::cos(polar));
    }
  }
  mesh.vertices.emplace_back(0, 0, -radius);
  const int south = static_cast<int>(mesh.vertices.size()) - 1;
  auto ring = [&](int i, int j) { return 1 + (i - 1) * segments + (j % segments); };
  for (int j = 0; j < segments; ++j) {
    mesh.triangles.push_back({0, ring(1, j), ring(1, j + 1)});
    for (int i = 1; i + 1 < rings; ++i) {
      mesh.triangles.push_back({ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)});
      mesh.triangles.push_back({ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)});
    }
    mesh.triangles.push_back({south, ring(rings - 1, j + 1), ring(rings - 1, j)});
  }
  return mesh;
}

void appendMesh(TriangleMesh& mesh, const TriangleMesh& part, const geometry::Rigid3& mesh_from_part) {
  const int offset = static_cast<int>(mesh.vertices.size());
  for (const auto& v : part.vertices) mesh.vertices.push_back(mesh_from_part * v);
  for (const auto& t : part.triangles) mesh.triangles.push_back({t[0] + offset, t[1] + offset, t[2] + offset});
}

}  // namespace hipnav::model
