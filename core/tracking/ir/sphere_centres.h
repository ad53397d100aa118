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
  std::string reason;                                   // why not ok
};

// The sphere's centre on the ray through `centre_px`: each valid depth pixel of the blob (value >= `bright`; its
// neighbours only when none has valid depth) is a point of the sphere's surface, which puts the centre at a range
// along the ray; the mean of those ranges within 3 robust sigmas of their median (flying pixels and the
// background dropped) is the answer. So the radius is added along the viewing ray and invalid or mixed depth
// does not bias it.
SphereCentre sphereCentreFromDepth(const sensors::TofFrame& frame, const Blob& blob, const Eigen::Vector2d& centre_px,
                                   double radius_mm, std::uint16_t bright);

// The seed's way, kept for the `lines` baseline: the binary centroid's pixel, unprojected with the mean valid
// depth of the blob, no radius correction.
SphereCentre seedSphereCentre(const sensors::TofFrame& frame, const Blob& blob);

}  // namespace hipnav::tracking::ir
