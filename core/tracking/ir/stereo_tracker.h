// IR marker targets tracked with a stereo pair (the headset's two front cameras, spheres lit by an IR emitter):
// blobs in both images, epipolar matching, triangulation, then the same identification and fit as the ToF. Poses
// are in the left camera's frame (`stereo_from_target`).
#pragma once

#include <vector>

#include "model/ir_target.h"
#include "sensors/frames.h"
#include "tracking/ir/blobs.h"
#include "tracking/ir/sphere_centres.h"
#include "tracking/ir/target_fit.h"
#include "tracking/ir/tof_tracker.h"

namespace hipnav::tracking::ir {

struct StereoTrackerOptions {
  IrMethod method = IrMethod::rigid;   // lines: the seed's binary blob centres and line reconstruction
  ThresholdRange threshold{200, 255};  // emitter-lit spheres on a dark image (8-bit)
  double min_distance_mm = 200;
  double max_distance_mm = 1500;
  double min_roundness = 0.5;
  double epipolar_tolerance_px = 1.5;  // a right blob's distance from the left blob's epipolar line
  // Each blob centre's sigma in pixels, across_px + across_px_per_sqrt_area / sqrt(area), gives the point's
  // covariance through the triangulation, plus along_floor_mm and across_floor_mm (the prior terms are unused).
  // Fitted to the simulated pair (whose centres are good to about 0.012 px); a real pair's residuals scale it up.
  CentreNoiseModel centre_noise{0, 0, 0.1, 0.01, 0.012, 0};
  TargetFitOptions fit;
  void validate() const;  // throws InvalidInput
};

// The point closest to two rays (origin, unit direction), and their gap; false when they are parallel.
bool triangulateMidpoint(const Eigen::Vector3d& o1, const Eigen::Vector3d& d1, const Eigen::Vector3d& o2,
                         const Eigen::Vector3d& d2, Eigen::Vector3d& point, double* gap = nullptr);

class StereoTargetTracker {
 public:
  // Throws InvalidInput for no targets, different sphere sizes, or bad options.
  explicit StereoTargetTracker(std::vector<model::IrTargetDefinition> targets, StereoTrackerOptions options = {});

  // Times: binarize (both images), blobs (both, with matching), unproject (triangulation), reconstruct.
  IrTrackingResult track(const sensors::StereoIrFrame& frame);

 private:
  std::vector<model::IrTargetDefinition> targets_;
  StereoTrackerOptions options_;
  std::vector<PixelRun> runs_;
  std::vector<Blob> blobs_;
};

}  // namespace hipnav::tracking::ir
