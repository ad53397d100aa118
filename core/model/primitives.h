// Closed triangle meshes of simple solids (the simulator's drill, occluders and marker carriers; the GUI's tools).
#pragma once

#include <Eigen/Core>

#include "geometry/rigid3.h"
#include "model/mesh.h"

namespace hipnav::model {

// An axis-aligned box of `size_mm` centred at `centre_mm`, outward-facing counter-clockwise triangles.
TriangleMesh makeBox(const Eigen::Vector3d& size_mm, const Eigen::Vector3d& centre_mm = Eigen::Vector3d::Zero());
// A capped cylinder along +z from z = z0_mm to z = z1_mm, `segments` facets around.
TriangleMesh makeCylinder(double radius_mm, double z0_mm, double z1_mm, int segments = 24);
// A UV sphere centred at the origin.
TriangleMesh makeSphere(double radius_mm, int rings = 12, int segments = 24);
// Appends `part`, moved by mesh_from_part, to `mesh`.
void appendMesh(TriangleMesh& mesh, const TriangleMesh& part, const geometry::Rigid3& mesh_from_part = {});

}  // namespace hipnav::model
