// Occlusion avoidance: when an obstacle enters the cone between the robot-held camera and the femur, a new camera
// pose on a sphere cap around the femur at the working distance that keeps the femur centred (the camera's z axis
// through the femur's centre), the cone to the femur's bounding sphere free of the obstacles, reachable (IK within
// the joint limits), and needing the least motion. OcclusionAvoidance re-plans when the obstacle moves.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "geometry/rigid3.h"
#include "registration/obstacles.h"
#include "robot/arm_model.h"
#include "robot/inverse_kinematics.h"

namespace hipnav::robot {

// An obstacle as a sphere in the base frame (radius 0: a point).
struct ObstacleSphere {
  Eigen::Vector3d centre_mm = Eigen::Vector3d::Zero();
  double radius_mm = 0;
  // Where the obstacle is expected to go, not where it is: it keeps the view's cone free, not the arm's pose.
  bool predicted = false;
};

struct ViewPlanOptions {
  double max_cap_angle_rad = 60.0 * 3.14159265358979323846 / 180;  // views within this of the cap axis
  double angular_step_rad = 5.0 * 3.14159265358979323846 / 180;    // spacing of the candidate views on the cap
  double clearance_mm = 15;                // obstacles stay this far outside the cone, and from the arm
  // The arm's links and the camera as capsules of this radius along the chain base, joints, flange, camera centre:
  // a view whose joints put the arm into an obstacle is not taken (the final pose only, not the way there).
  double arm_radius_mm = 80;
  double report_obstacle_radius_mm = 50;   // the size given to an ObstacleReport's centre (a hand, an instrument)
  double min_obstacle_move_mm = 20;        // OcclusionAvoidance re-plans when the obstacle moved more than this
  // When the free views at the working distance are all out of reach, the same search nearer the femur: at these
  // fractions of the working distance (decreasing), none nearer than min_distance_mm (the depth camera's near
  // range). A free view at any of these distances counts as already free.
  std::vector<double> nearer_fractions = {0.85, 0.7};
  double min_distance_mm = 300;
  // Camera rolls about its axis tried, in order, when the least-rotation orientation of a view is out of reach.
  std::vector<double> roll_offsets_rad = {0, 0.5, -0.5, 1.0, -1.0, 1.6, -1.6};
  IkOptions ik = [] {
    IkOptions o;
    o.max_restarts = 0;              // stay in the arm's current configuration family: no surprising jumps
    o.limit_margin_rad = 0.09;       // 5 deg kept from every limit
    return o;
  }();
  void validate() const;             // throws InvalidInput
};

struct ViewPlanInput {
  JointVector q_rad = JointVector::Zero();  // the arm now
  geometry::Rigid3 ee_from_cam;             // hand-eye calibration
  Eigen::Vector3d femur_centre_mm = Eigen::Vector3d::Zero();  // the femur's bounding sphere, base frame
  double femur_radius_mm = 40;
  double working_distance_mm = 0;           // camera centre to femur centre; 0: the current distance
  // The cap's axis (unit, from the femur towards the camera side; base frame); zero: the current view direction.
  Eigen::Vector3d cap_axis = Eigen::Vector3d::Zero();
  std::vector<ObstacleSphere> obstacles;
};

enum class ViewPlanStatus { already_free, moved, no_reachable_view };
const char* viewPlanStatusName(ViewPlanStatus status);

struct ViewPlanResult {
  ViewPlanStatus status = ViewPlanStatus::no_reachable_view;
  geometry::Rigid3 base_from_cam;         // the chosen view (the current one unless moved)
  JointVector q_rad = JointVector::Zero();  // its joints
  double distance_mm = 0;                 // camera to femur centre at the chosen view (nearer: see nearer_fractions)
  double view_change_rad = 0;             // angle on the sphere between the current and the chosen view direction
  double camera_travel_mm = 0;
  double move_time_s = 0;                 // largest joint change over its velocity limit: the motion's cost
  int candidates = 0;                     // views looked at, over every distance searched
  int free_candidates = 0;                // of which the cone was free
  int unreachable_candidates = 0;         // free but out of reach (or only with the arm in an obstacle)
  int arm_blocked_candidates = 0;         // of which some joints reached it, but with the arm in an obstacle
  std::string message;
  bool needsMotion() const { return status == ViewPlanStatus::moved; }
};

// Whether the cone from `camera_mm` to the sphere (femur_centre_mm, femur_radius_mm) is free of every obstacle (with
// `clearance_mm`). Obstacles behind the camera or beyond the femur's centre do not block.
bool coneIsFree(const Eigen::Vector3d& camera_mm, const Eigen::Vector3d& femur_centre_mm, double femur_radius_mm,
                const std::vector<ObstacleSphere>& obstacles, double clearance_mm);

// Whether the arm at q (links and camera as capsules of `radius_mm`) keeps `clearance_mm` from every obstacle that
// is not `predicted`.
bool armIsClear(const ArmModel& arm, const JointVector& q, const geometry::Rigid3& ee_from_cam,
                const std::vector<ObstacleSphere>& obstacles, double radius_mm, double clearance_mm);

// Candidate views in rings of growing angle around the current view direction, each ring's reachable free views
// compared by move time; the first ring with one wins. Free views all out of reach: the same nearer the femur
// (ViewPlanOptions::nearer_fractions). Throws InvalidInput for bad options or input (e.g. a working distance
// inside the femur's sphere); no reachable view is a result, never an exception.
ViewPlanResult planView(const ArmModel& arm, const ViewPlanInput& input, const ViewPlanOptions& options = {});

// The report's obstacle centre (camera frame at capture) as a sphere in the base frame.
ObstacleSphere obstacleFromReport(const registration::ObstacleReport& report, const geometry::Rigid3& base_from_cam_at_capture,
                                  double radius_mm);

// Keeps the view free over a run: fed every depth frame's obstacle report, it plans a new view when the cone is
// blocked, keeps the plan while the obstacle stays put, re-plans when it moves (or blocks the planned view), and
// says so when no view is reachable.
class OcclusionAvoidance {
 public:
  enum class Action {
    none,               // the view is free and no motion is under way
    keep_plan,          // moving to the planned view, still valid
    new_plan,           // a new view was planned: move there (plan())
    no_reachable_view,  // blocked and no free view reachable: stop and tell the user (plan().message)
  };
  struct Decision {
    Action action = Action::none;
    ViewPlanResult plan;
  };

  OcclusionAvoidance(ArmModel arm, geometry::Rigid3 ee_from_cam, ViewPlanOptions options = {});  // throws InvalidInput

  // `report` from the depth frame taken at joints `q_rad`; the femur's bounding sphere in the base frame.
  Decision update(const registration::ObstacleReport& report, const JointVector& q_rad,
                  const Eigen::Vector3d& femur_centre_mm, double femur_radius_mm);
  // The same with the obstacle as points or spheres in the base frame (empty: the view is clear); its movement is
  // that of their centroid.
  Decision update(const std::vector<ObstacleSphere>& obstacles, const JointVector& q_rad, const Eigen::Vector3d& femur_centre_mm,
                  double femur_radius_mm);
  const std::optional<ViewPlanResult>& activePlan() const { return plan_; }
  // Takes the working distance and cap axis again at the next update and drops the plan (after the camera was
  // placed by hand).
  void resetWorkingView() {
    view_set_ = false;
    plan_.reset();  // planned from where the camera was
    planned_for_.reset();
    no_view_.reset();
  }
  int plansMade() const { return plans_made_; }

 private:
  ArmModel arm_;
  geometry::Rigid3 ee_from_cam_;
  ViewPlanOptions options_;
  std::optional<ViewPlanResult> plan_;
  std::optional<Eigen::Vector3d> planned_for_;  // the centroid of the obstacle the active plan avoids
  // The last search that found no reachable view, for that obstacle centroid and those joints: not searched again
  // (up to three distances of IK) until the obstacle moves or the arm does.
  std::optional<ViewPlanResult> no_view_;
  Eigen::Vector3d no_view_for_ = Eigen::Vector3d::Zero();
  JointVector no_view_q_ = JointVector::Zero();
  // The working view, taken at the first update: every plan stays on its sphere and cap.
  bool view_set_ = false;
  double working_distance_mm_ = 0;
  Eigen::Vector3d cap_axis_ = Eigen::Vector3d::Zero();
  int plans_made_ = 0;
};

}  // namespace hipnav::robot
