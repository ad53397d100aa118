// The guidance engine: the drill against the plan, in the femur (plan) frame, and the arrow's head and shaft
// states. Green only on fresh, valid data whose predicted error is within the plan's tracking budget: anything
// missing, lost, older than the plan's max_pose_age_ms, of unknown error or predicted worse than the budget shows as
// not tracked, never as the last green.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>

#include "base/time.h"
#include "geometry/frame_graph.h"
#include "geometry/rigid3.h"
#include "plan/plan.h"

namespace hipnav::guidance {

enum class Indicator { green, red, not_tracked };
const char* indicatorName(Indicator indicator);

// The planned hole and its thresholds, with the bullseye's axes: u is the femur's +x (anterior) made
// perpendicular to the planned direction (+y when the direction is along x), v = direction x u.
struct GuidanceTarget {
  Eigen::Vector3d entry_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d u = Eigen::Vector3d::UnitX();
  Eigen::Vector3d v = Eigen::Vector3d::UnitY();
  double position_threshold_mm = 3.0;
  double angle_threshold_deg = 2.5;
  double max_pose_age_ms = 100.0;
  double budget_position_mm = 3.0;  // the 99 % predicted error of the tip ...
  double budget_angle_deg = 2.5;    // ... and of the axis's direction, beyond which nothing is shown
};
// Throws InvalidInput for a zero direction or non-positive thresholds.
GuidanceTarget targetFromPlan(const plan::Plan& plan);

// Where the drill is with respect to the planned hole (femur frame, mm and degrees).
struct DrillErrors {
  double position_error_mm = 0;   // tip to planned entry
  double angle_error_deg = 0;     // drill axis to planned direction
  double lateral_offset_mm = 0;   // tip to the planned axis line
  double depth_mm = 0;            // tip along the planned direction from the entry (+: beyond the entry, drilled)
  Eigen::Vector2d bullseye_mm = Eigen::Vector2d::Zero();   // tip offset on (u, v), perpendicular to the direction
  Eigen::Vector2d bullseye_deg = Eigen::Vector2d::Zero();  // axis tilt towards u and towards v
};
DrillErrors drillErrors(const GuidanceTarget& target, const geometry::Rigid3& femur_from_drill);

// The 99 % bounds the chain's covariance predicts for the drill in the femur frame: of the tip, which is where it
// matters (at the entry when the head can be green: the femur's error there and the drill's at its tip), and of the
// axis's direction.
struct PredictedError {
  double tip_mm = 0;
  double axis_deg = 0;
};
PredictedError predictedDrillError(const geometry::Rigid3& femur_from_drill, const geometry::PoseCovariance& covariance);

struct GuidanceState {
  Indicator head = Indicator::not_tracked;   // green iff the tip is within position_threshold_mm of the entry
  Indicator shaft = Indicator::not_tracked;  // green iff the axis is within angle_threshold_deg of the direction
  std::optional<DrillErrors> errors;         // absent when not tracked
  std::string reason;                        // why not tracked ("" when tracked)
  std::optional<TimePoint> oldest_input;     // the stamp of the oldest pose the state rests on
  std::optional<PredictedError> predicted;   // when the chain's error is known (also when over budget)
  bool tracked() const { return errors.has_value(); }
};

// The state for femur_from_drill as the frame graph resolves it at `now`: not tracked when the lookup failed (no
// path: a pose is lost; stale: too old), when it carries no covariance, or when its predicted error exceeds the
// budget, with the reason.
GuidanceState evaluateGuidance(const GuidanceTarget& target, const geometry::FrameLookup& femur_from_drill);
// Resolves femur_from_drill in `graph` through poses no older than the target's max_pose_age_ms at `now`.
GuidanceState evaluateGuidance(const GuidanceTarget& target, const geometry::FrameGraph& graph, TimePoint now);

}  // namespace hipnav::guidance
