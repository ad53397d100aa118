// IR tracking, step 3: from a blob to the 3-D centre of its sphere.
#pragma once

#include <Eigen/Core>
#include <string>

#include "sensors/frames.h"
#include "tracking/ir/blobs.h"

namespace hipnav::tracking::ir {

// Sub-pixel centre of a blob: the centroid of (value - background) over the blob's box grown by `margin` pixels,
// the background being the median of the box's outer ring. Edge pixels that are only partly covered by the
// sphere weigh by their coverage, which the binary centroid ignores.
Eigen::Vector2d weightedCentre(const sensors::ImageU16& image, const Blob& blob, int margin = 2);
Eigen::Vector2d weightedCentre(const sensors::ImageU8& image, const Blob& blob, int margin = 2);

// The unit ray through a sub-pixel position (col, row) of a ToF sensor, bilinear in its unprojection map.
Eigen::Vector3d unprojectRay(const sensors::UnprojectionMap& map, const Eigen::Vector2d& col_row);

struct SphereCentre {
  bool ok = false;
  Eigen::Vector3d centre_mm = Eigen::Vector3d::Zero();  // sensor frame
  int depth_pixels = 0;                                 // pixels that agreed
  double range_sd_mm = 0;                               // the spread of their ranges (0 for one pixel)
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero(); // of centre_mm, from the noise model (see below)
  std::string reason;                                   // why not ok
};

// How uncertain a ToF sphere centre is, 1 sigma. Along the ray: each depth pixel's range has the variance
// (`prior_range_sd_per_mm` x range)^2 plus its footprint's slope on the sphere; their inverse-variance mean's
// variance is scaled by the pixels' own spread against that model (pooled with it, worth `prior_pixels`, since a
// few pixels say little about their spread), plus `along_floor_mm` for what averaging cannot remove (the radius
// model, mixed pixels). Across: `across_floor_mm` plus `across_px` + `across_px_per_sqrt_area` / sqrt(blob area)
// pixels at the centre's range. The defaults are fitted to the simulated HoloLens sensors, conservatively
// (tests/core/tracking/ir/integrity_test.cpp measures them); a real sensor that is worse shows it in the fit's
// residuals, which scale the pose's covariance up.
struct CentreNoiseModel {
  double prior_range_sd_per_mm = 0.0025;
  double prior_pixels = 2;
  double along_floor_mm = 0.15;
  double across_floor_mm = 0.3;
  double across_px = 0.02;
  double across_px_per_sqrt_area = 0;
  void validate() const;  // throws InvalidInput
};

// The sphere's centre on the ray through `centre_px`: each valid depth pixel of the blob (value >= `bright`; its
// neighbours only when none has valid depth) is a point of the sphere's surface, which puts the centre at a range
// along the ray; the mean of those ranges within 3 robust sigmas of their median (flying pixels and the
// background dropped) is the answer. So the radius is added along the viewing ray and invalid or mixed depth
// does not bias it.
// The covariance follows `noise`.
SphereCentre sphereCentreFromDepth(const sensors::TofFrame& frame, const Blob& blob, const Eigen::Vector2d& centre_px,
                                   double radius_mm, std::uint16_t bright, const CentreNoiseModel& noise = {});

// The seed's way, kept for the `lines` baseline: the binary centroid's pixel, unprojected with the mean valid
// depth of the blob, no radius correction.
SphereCentre seedSphereCentre(const sensors::TofFrame& frame, const Blob& blob);

}  // namespace hipnav::tracking::ir
