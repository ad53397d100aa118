// IR marker targets tracked in ToF frames (HoloLens short-throw reflectivity + depth, or AHAT active brightness):
// binarize -> blobs -> sphere centres -> identification and pose, each step timed.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "model/ir_target.h"
#include "sensors/frames.h"
#include "tracking/ir/blobs.h"
#include "tracking/ir/sphere_centres.h"
#include "tracking/ir/target_fit.h"

namespace hipnav::tracking::ir {

enum class IrMethod { rigid, lines };
const char* irMethodName(IrMethod method);

// Throws InvalidInput (naming `who`) for no targets, fewer than 3 spheres, a bad diameter or mixed diameters.
void validateTargets(const std::vector<model::IrTargetDefinition>& targets, const std::string& who);

// Step 4 of both trackers: identification and fit, then for `lines` the seed's reconstruction (which had no
// fit-quality gate, so identified targets are kept whatever their RMS).
std::vector<TargetPose> reconstructTargets(const SpherePoints& measured, const std::vector<model::IrTargetDefinition>& targets,
                                           const TargetFitOptions& fit, IrMethod method);
std::vector<TargetPose> allLost(const std::vector<model::IrTargetDefinition>& targets, const std::string& reason);

struct TofTrackerOptions {
  IrMethod method = IrMethod::rigid;
  bool custom_threshold = false;   // false: defaultThreshold() of the frame's reflectivity bits
  ThresholdRange threshold;
  double min_distance_mm = 200;    // the range of sphere distances the blob filter expects
  double max_distance_mm = 1500;
  double min_roundness = 0.5;
  int centre_margin_px = 2;        // the box around a blob that its weighted centre looks at
  CentreNoiseModel centre_noise;   // each centre's covariance, for the pose's predicted error
  // Frames whose depth is coded coarser than this (TofSensorModel::depth_step_mm) are refused: every target lost
  // with the reason. The AHAT's H.264/H.265 depth (4 mm steps, and beyond 1020 mm wrapped into the near range by the
  // server's 8-bit luma) gave a pose 555 mm off as ok in a capture (docs/hl2ss.md); raise it only to measure.
  int max_depth_step_mm = 1;
  TargetFitOptions fit;
  void validate() const;           // throws InvalidInput
};

struct IrStepTimes {
  double binarize_ms = 0, blobs_ms = 0, unproject_ms = 0, reconstruct_ms = 0, total_ms = 0;
};

struct IrTrackingResult {
  std::vector<TargetPose> targets;           // one per tracker target, in order
  std::vector<Eigen::Vector3d> points_mm;    // measured sphere centres (sensor frame)
  std::vector<Eigen::Matrix3d> point_covariances;  // of each, mm^2
  int blobs_found = 0;
  int blobs_kept = 0;
  IrStepTimes times;
};

class TofTargetTracker {
 public:
  // Throws InvalidInput for no targets, targets with different sphere sizes, or bad options.
  explicit TofTargetTracker(std::vector<model::IrTargetDefinition> targets, TofTrackerOptions options = {});

  // A bad frame (missing map, sizes that disagree) gives every target `lost` with the reason. Reuses its buffers:
  // one thread at a time.
  IrTrackingResult track(const sensors::TofFrame& frame);

  const std::vector<model::IrTargetDefinition>& targets() const { return targets_; }
  const TofTrackerOptions& options() const { return options_; }

 private:
  std::vector<model::IrTargetDefinition> targets_;
  TofTrackerOptions options_;
  // The valid region and blob filter of the last unprojection map seen (constant per sensor).
  const sensors::UnprojectionMap* map_ = nullptr;
  std::shared_ptr<const sensors::UnprojectionMap> map_owner_;
  ValidRegion region_;
  BlobFilter filter_;
  std::vector<PixelRun> runs_;
  std::vector<Blob> blobs_;
};

}  // namespace hipnav::tracking::ir
