// Cross-sections of a closed mesh by a plane: the closed loops where the plane cuts the surface, with the area and
// centroid of the region each encloses. The femur's anatomy is measured on these (shaft centroids, neck sections).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "model/mesh.h"

namespace hipnav::model {

struct SliceLoop {
  std::vector<Eigen::Vector3d> points;  // in order around the loop (the last joins the first), mm
  double area_mm2 = 0;                  // of the enclosed planar region
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  // of that region
};

// The loops of `mesh` cut by the plane through `point` with normal `normal` (normalised here). Vertices on the
// plane count as above it, so every crossing is on an edge. Open chains (a mesh with holes) are dropped.
std::vector<SliceLoop> sliceMesh(const TriangleMesh& mesh, const Eigen::Vector3d& point, const Eigen::Vector3d& normal);

// The largest loop whose region contains `near` (projected onto the plane; for a model made of overlapping parts
// the outermost), or else the loop whose centroid is nearest; null for no loops.
const SliceLoop* loopAround(const std::vector<SliceLoop>& loops, const Eigen::Vector3d& near, const Eigen::Vector3d& normal);

// Whether `p` (projected onto the loop's plane) lies inside the loop; and the 3-D distance from `p` to the loop's
// boundary (for a point in the plane, the in-plane distance).
bool loopContains(const SliceLoop& loop, const Eigen::Vector3d& p, const Eigen::Vector3d& normal);
double distanceToLoop(const SliceLoop& loop, const Eigen::Vector3d& p);

}  // namespace hipnav::model
