// Femoral anatomy from the surface model: the head sphere, the neck and shaft axes, the neck-shaft (CCD) angle,
// the posterior condylar axis and the femoral anatomical frame in which guide holes are measured.
//
// The anatomical frame (`femur_from_anatomical`): origin at the femoral head's centre; z along the shaft axis,
// pointing proximally; y anterior, perpendicular to z and to the posterior condylar axis; x = y x z (the
// patient's right, for either side: lateral for a right femur, medial for a left one). The coronal plane is x-z,
// the transverse plane x-y. For a direction h pointing along a guide hole towards the head:
//   stem-shaft angle = the angle, in the coronal plane, between h and the distal shaft direction (-z);
//   inclination      = 180 deg - stem-shaft angle (the angle from +z): larger is more varus, so a positive
//                      inclination difference is relative varus, as in the seed;
//   version          = the angle, in the transverse plane, from the medial direction to h, positive towards
//                      anterior (anteversion).
// Without the distal femur (a proximal model), y is taken perpendicular to the plane of the shaft and neck axes,
// and version is 0 by construction (reported as unavailable).
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>

#include "geometry/rigid3.h"
#include "model/mesh.h"
#include "plan/plan.h"

namespace hipnav::plan {

struct SphereFit {
  Eigen::Vector3d centre_mm = Eigen::Vector3d::Zero();
  double radius_mm = 0;
  double rms_mm = 0;  // RMS distance of the points used from the sphere
  int points = 0;
};

struct AxisLine {
  Eigen::Vector3d point_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  // unit
};

struct FemurAnatomy {
  SphereFit head;
  AxisLine shaft;  // direction: proximal
  AxisLine neck;   // through the head centre; direction: from the neck towards the head (medial-superior)
  Eigen::Vector3d neck_centre_mm = Eigen::Vector3d::Zero();  // centroid of the narrowest neck section
  double neck_area_mm2 = 0;      // of that section
  double neck_diameter_mm = 0;   // the diameter of a circle of that area
  double ccd_deg = 0;            // neck-shaft angle: the neck's stem-shaft angle, in the coronal plane (not 3-D)
  double neck_version_deg = 0;   // anteversion of the neck axis (0 without the distal femur)
  bool has_condyles = false;
  Eigen::Vector3d medial_condyle_mm = Eigen::Vector3d::Zero();   // posterior-most points (with has_condyles)
  Eigen::Vector3d lateral_condyle_mm = Eigen::Vector3d::Zero();
  Side side = Side::unknown;     // detected from the condyles; for a proximal model, the one given (or unknown)
  geometry::Rigid3 femur_from_anatomical;
  double length_mm = 0;          // along the shaft axis

  Eigen::Vector3d medial() const;  // unit, in the femur frame
  // For a direction (either sense) of a hole: the sense towards the head, and its angles in the frame above.
  Eigen::Vector3d towardsHead(const Eigen::Vector3d& direction) const;
  double stemShaftAngleDeg(const Eigen::Vector3d& direction) const;
  double inclinationDeg(const Eigen::Vector3d& direction) const { return 180.0 - stemShaftAngleDeg(direction); }
  double versionDeg(const Eigen::Vector3d& direction) const;
};

struct AnatomyOptions {
  // With the condyles, a given side must agree with the detected one (InvalidInput otherwise); a proximal model's
  // side cannot be detected and is taken from here.
  Side side = Side::unknown;
  int samples = 30000;        // surface samples the fits use
  std::uint64_t seed = 1;     // of the samples and the head's RANSAC
  void validate() const;      // throws InvalidInput
};

// Throws InvalidInput with the reason when the model does not look like a femur (no spherical head at either
// end, no shaft, no neck).
FemurAnatomy analyzeFemur(const model::TriangleMesh& mesh, const AnatomyOptions& options = {});

// Robust sphere fit: RANSAC on pairs of points whose normals meet at a centre, scored by the points on the sphere
// whose normals point away from its centre, the consensus then grown and refined by geometric
// least squares on the inliers (within `inlier_mm`). Radius limits in mm. Throws InvalidInput when nothing fits.
SphereFit fitSphere(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector3d>& normals,
                    double min_radius_mm, double max_radius_mm, double inlier_mm, std::uint64_t seed);

}  // namespace hipnav::plan
