// Point-to-plane ICP of depth points onto the femur model, written for the tracking loop: closest points from a
// precomputed grid (closest_point_grid.h), only model points facing the camera, a Huber-weighted Gauss-Newton step
// on the 6 pose parameters, correspondence distance shrinking with the residuals. Each frame warm-starts from the
// last pose. tests/benchmarks/registration_bench.cpp compares it with pcl::IterativeClosestPoint on the same job.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "geometry/pose_covariance.h"
#include "geometry/rigid3.h"
#include "registration/closest_point_grid.h"

namespace hipnav::registration {

// The model as ICP sees it: dense surface points with outward normals (femur frame, mm) and their lookup grid.
struct SurfaceModel {
  std::vector<Eigen::Vector3f> points;
  std::vector<Eigen::Vector3f> normals;
  ClosestPointGrid grid;
};
// Samples the mesh surface at about `spacing_mm`, keeping points within `region` of the femur frame if its radius
// is positive. Throws InvalidInput for a mesh without area or a region that holds no surface.
struct ModelRegion {
  Eigen::Vector3d centre_mm = Eigen::Vector3d::Zero();
  double radius_mm = 0;  // 0: the whole model
};

struct IcpOptions {
  int max_iterations = 30;
  double max_correspondence_mm = 10.0;  // at the start; then 3 x the robust RMS, never below min_correspondence_mm
  double min_correspondence_mm = 3.0;   // about 3 sigma of the depth noise and quantisation at 700 mm
  double fitness_distance_mm = 3.0;     // the fit's judgement uses a fixed distance, not the shrinking one
  double huber_mm = 1.0;
  double converged_rotation_rad = 1e-5;
  // The inliers count as at most this many independent measurements in the covariance: a depth camera's errors
  // are correlated over neighbouring pixels (its smoothing, its per-region bias), so thousands of points do not
  // average down as if independent. An estimate: about one per 10 x 10 pixel patch of the femur's view.
  double independent_points = 100;
  double converged_translation_mm = 1e-3;
  int min_correspondences = 50;
};

enum class IcpTermination { converged, max_iterations, too_few_correspondences, degenerate };
const char* terminationName(IcpTermination t);

struct IcpResult {
  geometry::Rigid3 cam_from_femur;
  double fitness = 0;     // share of the scene points within fitness_distance_mm of the camera-facing model surface
  double rmse_mm = 0;     // point-to-plane RMS of those inliers (at the final pose)
  int iterations = 0;
  int correspondences = 0;
  // How well the inliers pin all six degrees of freedom: the smallest over the largest eigenvalue of the
  // point-to-plane normal matrix (rotations about the inliers' centroid, scaled by their RMS radius). Near 0 the
  // view is ambiguous: a sphere-like patch (the femoral head alone) turns freely about its centre.
  double constraint = 0;
  // Of cam_from_femur (geometry/pose_covariance.h): the point-to-plane normal matrix of the final inliers with their
  // residual variance, scaled for neighbouring pixels' errors being correlated (see IcpOptions).
  geometry::PoseCovariance covariance = geometry::PoseCovariance::Identity() * 1e6;
  IcpTermination termination = IcpTermination::max_iterations;
};

// Scene points in the camera frame; the guess is cam_from_femur. Throws InvalidInput for bad options.
IcpResult alignSurface(const std::vector<Eigen::Vector3f>& scene_cam, const SurfaceModel& model,
                       const geometry::Rigid3& cam_from_femur_guess, const IcpOptions& options = {});

}  // namespace hipnav::registration
