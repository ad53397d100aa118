// IR tracking, step 4: which measured points are which target's spheres, and the target's pose.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "geometry/rigid3.h"
#include "model/ir_target.h"

namespace hipnav::tracking::ir {

struct TargetFitOptions {
  double distance_tolerance_mm = 4.0;  // a measured inter-sphere distance may differ this much from the design
  double max_rms_mm = 1.5;             // above: bad_fit
  bool allow_one_hidden = true;        // a 4-sphere target is still tracked from 3
  int max_search_steps = 1000000;      // points tried; bounds the time (a few ms) on frames full of spurious points
  int max_points = 256;                // more candidate points than this: lost (a frame full of glints)
  void validate() const;               // throws InvalidInput
};

enum class TargetStatus { ok, lost, ambiguous, bad_fit };
const char* targetStatusName(TargetStatus status);

struct TargetPose {
  std::string target;
  TargetStatus status = TargetStatus::lost;
  std::string reason;                  // why not ok
  geometry::Rigid3 sensor_from_target;
  double rms_mm = 0;                   // of the rigid fit
  std::vector<int> point_of_sphere;    // measured point index per sphere of the definition, -1 = not seen
  int spheres_used = 0;
};

// A `lost` pose of `target` with the reason (every sphere unseen).
TargetPose lostPose(const model::IrTargetDefinition& target, const std::string& reason);

// rigid (the default): the assignment of points to spheres whose distances all agree, with the most spheres and
// then the smallest fit error; the pose is the least-squares rigid fit of the design onto those points. Points
// used by one target are not used by another (targets in the order given).
std::vector<TargetPose> fitTargets(const std::vector<Eigen::Vector3d>& points,
                                   const std::vector<model::IrTargetDefinition>& targets, const TargetFitOptions& options);

// The seed's reconstruction, kept as the `lines` baseline: once the spheres are identified, the lines through the
// two pairs of opposite spheres (the pairing whose lines pass closest), their closest point as the origin, the
// first line as x and the lines' normal as z. Only for 4-sphere targets with all 4 seen; the pose maps the design's
// own line construction onto the measured one.
TargetPose linesPose(const std::vector<Eigen::Vector3d>& points, const model::IrTargetDefinition& target,
                     const TargetPose& identified);

}  // namespace hipnav::tracking::ir
