// IR tracking, step 4: which measured points are which target's spheres, and the target's pose.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "geometry/rigid3.h"
#include "model/ir_target.h"
#include "geometry/pose_covariance.h"

namespace hipnav::tracking::ir {

struct TargetFitOptions {
  double distance_tolerance_mm = 4.0;  // a measured inter-sphere distance may differ this much from the design
  // bad_fit: an RMS above max_rms_mm that the centres' noise model does not explain either (the residuals more
  // than max_residual_scale times what it predicts): far sensors are noisy, not wrong.
  double max_rms_mm = 1.5;
  double max_residual_scale = 2.0;
  bool allow_one_hidden = true;        // a 4-sphere target is still tracked from 3
  int max_search_steps = 1000000;      // points tried; bounds the time (a few ms) on frames full of spurious points
  int max_points = 256;                // more candidate points than this: lost (a frame full of glints)
  // The quality budget: a pose whose predicted error (99 % bound, at the target's origin) is above it is
  // `uncertain`. The default only keeps out poses no use can take (a wrong triangle, an outlying centre); the
  // guidance's budget is tighter and applies at the point that matters (the plan's entry, the drill tip).
  double max_predicted_error_mm = 5.0;
  double max_predicted_rotation_deg = 5.0;
  double default_point_sigma_mm = 0.5;  // per axis, for points given without a covariance
  void validate() const;               // throws InvalidInput
};

// ok; lost (too little seen); ambiguous (two placements fit); bad_fit (RMS too large); inconsistent (a sphere left
// out of the fit should have been seen: a wrong triangle); uncertain (the predicted error is above the budget).
enum class TargetStatus { ok, lost, ambiguous, bad_fit, inconsistent, uncertain };
const char* targetStatusName(TargetStatus status);

struct TargetPose {
  std::string target;
  TargetStatus status = TargetStatus::lost;
  std::string reason;                  // why not ok
  geometry::Rigid3 sensor_from_target;
  double rms_mm = 0;                   // of the rigid fit
  std::vector<int> point_of_sphere;    // measured point index per sphere of the definition, -1 = not seen
  int spheres_used = 0;
  // The fit's uncertainty (pose_quality.h) and its 99 % bounds at the target's origin; zero until fitted.
  geometry::PoseCovariance covariance = geometry::PoseCovariance::Zero();
  double predicted_error_mm = 0;
  double predicted_rotation_deg = 0;
  double residual_scale = 1;
  std::string hidden_sphere;           // why the sphere left out was not seen, for a 3-of-4 fit
};

// Why a sphere that a fit leaves out gave no point, asked of the sensor's images. A 3-sphere solution of a
// 4-sphere target is accepted only when the image explains the fourth: outside the view, behind something nearer,
// or in a bright region not kept as a sphere (merged with a glint, cut by the edge). Otherwise the three points
// are likely a wrong triangle (two spheres and a glint).
struct HiddenSphereVerdict {
  bool explained = false;
  std::string why;  // "outside the view", "occluded (something 85 mm nearer)", "merged with a bright blob", or why not
};
class SphereVisibility {
 public:
  virtual ~SphereVisibility() = default;
  virtual HiddenSphereVerdict explainMissing(const Eigen::Vector3d& centre_mm, double radius_mm) const = 0;
};

// What the trackers measured, for the fit: points (sensor frame), optionally their covariances (else isotropic
// default_point_sigma_mm) and the images to ask about hidden spheres (without them a 3-of-4 fit is never ok).
struct SpherePoints {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Matrix3d> covariances;
  const SphereVisibility* visibility = nullptr;
};

// A `lost` pose of `target` with the reason (every sphere unseen).
TargetPose lostPose(const model::IrTargetDefinition& target, const std::string& reason);

// rigid (the default): the assignment of points to spheres whose distances all agree, with the most spheres and
// then the smallest fit error; the pose is the least-squares rigid fit of the design onto those points. Points
// used by one target are not used by another (targets in the order given).
std::vector<TargetPose> fitTargets(const SpherePoints& measured, const std::vector<model::IrTargetDefinition>& targets,
                                   const TargetFitOptions& options);
// Points alone: isotropic covariances and no image, so a fit that leaves a sphere out is `inconsistent`.
inline std::vector<TargetPose> fitTargets(const std::vector<Eigen::Vector3d>& points,
                                          const std::vector<model::IrTargetDefinition>& targets, const TargetFitOptions& options) {
  return fitTargets(SpherePoints{points, {}, nullptr}, targets, options);
}

// The seed's reconstruction, kept as the `lines` baseline: once the spheres are identified, the lines through the
// two pairs of opposite spheres (the pairing whose lines pass closest), their closest point as the origin, the
// first line as x and the lines' normal as z. Only for 4-sphere targets with all 4 seen; the pose maps the design's
// own line construction onto the measured one.
TargetPose linesPose(const std::vector<Eigen::Vector3d>& points, const model::IrTargetDefinition& target,
                     const TargetPose& identified);

}  // namespace hipnav::tracking::ir
