// Why a target's sphere gave no point, asked of the frame it should be in (see SphereVisibility in target_fit.h).
#pragma once

#include <Eigen/Core>
#include <optional>

#include "sensors/frames.h"
#include "tracking/ir/blobs.h"
#include "tracking/ir/target_fit.h"

namespace hipnav::tracking::ir {

// The sub-pixel (col, row) whose ray in `map` passes through `point_mm` (sensor frame): a pinhole guess from the
// map's centre, refined by Gauss-Newton on the map itself (a distorted lens is fine). Empty when the point is
// behind the sensor or the refinement leaves the image.
std::optional<Eigen::Vector2d> projectThroughMap(const sensors::UnprojectionMap& map, const Eigen::Vector3d& point_mm);

// A ToF frame: a missing sphere is explained when it projects outside the valid circle, when its disc holds
// bright pixels (a blob that was not kept: merged with a glint, cut by the edge, too small), or when most of
// its disc's depth is clearly nearer than the sphere (a hand, an instrument, the bone in front).
class TofSphereVisibility : public SphereVisibility {
 public:
  TofSphereVisibility(const sensors::TofFrame& frame, ThresholdRange bright) : frame_(frame), bright_(bright) {}
  HiddenSphereVerdict explainMissing(const Eigen::Vector3d& centre_mm, double radius_mm) const override;

 private:
  const sensors::TofFrame& frame_;
  ThresholdRange bright_;
};

// A stereo IR pair (poses in the left camera's frame): explained when the sphere projects outside either image or
// its disc is bright in either. An occluder is dark on the emitter-lit image, as a missing sphere is, so a sphere
// dark in both images is never explained: with one sphere hidden, stereo tracking waits for it.
class StereoSphereVisibility : public SphereVisibility {
 public:
  StereoSphereVisibility(const sensors::StereoIrFrame& frame, ThresholdRange bright) : frame_(frame), bright_(bright) {}
  HiddenSphereVerdict explainMissing(const Eigen::Vector3d& centre_mm, double radius_mm) const override;

 private:
  const sensors::StereoIrFrame& frame_;
  ThresholdRange bright_;
};

}  // namespace hipnav::tracking::ir
