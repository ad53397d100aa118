// Candidate views on a sphere cap around the femur, searched ring by ring outwards from the current view.
#include "robot/view_planner.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>
#include <sstream>

#include "base/error.h"

namespace hipnav::robot {
namespace {

constexpr double kDeg = std::numbers::pi / 180;

// Two unit vectors perpendicular to `u` and to each other.
std::pair<Eigen::Vector3d, Eigen::Vector3d> basisAround(const Eigen::Vector3d& u) {
  const Eigen::Vector3d helper = std::abs(u.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d e1 = u.cross(helper).normalized();
  return {e1, u.cross(e1)};
}

double moveTime(const ArmModel& arm, const JointVector& from, const JointVector& to) {
  return (to - from).cwiseAbs().cwiseQuotient(arm.max_velocity_rad_s).maxCoeff();
}

std::string fmt(double v, int precision = 1) {
  std::ostringstream s;
  s.precision(precision);
  s << std::fixed << v;
  return s.str();
}

}  // namespace

const char* viewPlanStatusName(ViewPlanStatus status) {
  switch (status) {
    case ViewPlanStatus::already_free: return "already_free";
    case ViewPlanStatus::moved: return "moved";
    case ViewPlanStatus::no_reachable_view: return "no_reachable_view";
  }
  return "unknown";
}

void ViewPlanOptions::validate() const {
  if (!(max_cap_angle_rad > 0 && max_cap_angle_rad < std::numbers::pi / 2 + 1e-12))
    throw InvalidInput("view plan options: max_cap_angle_rad must be in (0, 90 deg]");
  if (!(angular_step_rad > 0.1 * kDeg && angular_step_rad <= max_cap_angle_rad))
    throw InvalidInput("view plan options: angular_step_rad must be in [0.1 deg, max_cap_angle_rad]");
  if (!(clearance_mm >= 0) || !(report_obstacle_radius_mm >= 0) || !(min_obstacle_move_mm >= 0) || !(arm_radius_mm >= 0))
    throw InvalidInput("view plan options: clearance, obstacle and arm radius and re-plan distance must not be negative");
  if (roll_offsets_rad.empty()) throw InvalidInput("view plan options: roll_offsets_rad needs at least one roll (0)");
  for (std::size_t i = 0; i < nearer_fractions.size(); ++i) {
    const double f = nearer_fractions[i];
    if (!(f > 0 && f < 1)) throw InvalidInput("view plan options: nearer_fractions must be in (0, 1), not " + fmt(f, 3));
    if (i > 0 && !(f < nearer_fractions[i - 1])) throw InvalidInput("view plan options: nearer_fractions must decrease");
  }
  if (!(min_distance_mm >= 0)) throw InvalidInput("view plan options: min_distance_mm must not be negative");
  ik.validate();
}

bool coneIsFree(const Eigen::Vector3d& camera_mm, const Eigen::Vector3d& femur_centre_mm, double femur_radius_mm,
                const std::vector<ObstacleSphere>& obstacles, double clearance_mm) {
  const Eigen::Vector3d to_femur = femur_centre_mm - camera_mm;
  const double distance = to_femur.norm();
  const Eigen::Vector3d axis = to_femur / distance;
  const double half_angle = std::asin(std::min(1.0, femur_radius_mm / distance));
  for (const ObstacleSphere& o : obstacles) {
    const Eigen::Vector3d v = o.centre_mm - camera_mm;
    const double margin = o.radius_mm + clearance_mm;
    if (v.norm() < margin) return false;  // touching the camera
    const double along = v.dot(axis);
    if (along <= 0 || along > distance) continue;  // behind the camera, or behind the femur's centre
    const double perpendicular = (v - along * axis).norm();
    // Distance from the obstacle's centre to the cone's surface (negative inside).
    const double outside = perpendicular * std::cos(half_angle) - along * std::sin(half_angle);
    if (outside < margin) return false;
  }
  return true;
}

bool armIsClear(const ArmModel& arm, const JointVector& q, const geometry::Rigid3& ee_from_cam,
                const std::vector<ObstacleSphere>& obstacles, double radius_mm, double clearance_mm) {
  if (obstacles.empty()) return true;
  std::vector<Eigen::Vector3d> chain;
  for (const geometry::Rigid3& link : arm.linkPoses(q)) chain.push_back(link.translation());
  const geometry::Rigid3 base_from_ee = arm.forward(q);
  chain.push_back(base_from_ee.translation());
  chain.push_back((base_from_ee * ee_from_cam).translation());
  for (std::size_t i = 0; i + 1 < chain.size(); ++i) {
    const Eigen::Vector3d a = chain[i], ab = chain[i + 1] - chain[i];
    const double length2 = ab.squaredNorm();
    for (const ObstacleSphere& o : obstacles) {
      if (o.predicted) continue;
      const double t = length2 > 0 ? std::clamp((o.centre_mm - a).dot(ab) / length2, 0.0, 1.0) : 0.0;
      if ((o.centre_mm - (a + t * ab)).norm() < o.radius_mm + radius_mm + clearance_mm) return false;
    }
  }
  return true;
}

ObstacleSphere obstacleFromReport(const registration::ObstacleReport& report, const geometry::Rigid3& base_from_cam_at_capture,
                                  double radius_mm) {
  return {base_from_cam_at_capture * report.obstacle_centre_mm, radius_mm};
}

ViewPlanResult planView(const ArmModel& arm, const ViewPlanInput& in, const ViewPlanOptions& options) {
  options.validate();
  if (!(in.femur_radius_mm > 0)) throw InvalidInput("view planning: the femur's radius must be positive");
  const geometry::Rigid3 base_from_cam = arm.forward(in.q_rad) * in.ee_from_cam;
  const Eigen::Vector3d camera = base_from_cam.translation();
  const Eigen::Vector3d offset = camera - in.femur_centre_mm;
  const double distance = in.working_distance_mm > 0 ? in.working_distance_mm : offset.norm();
  if (!(distance > in.femur_radius_mm * 1.05))
    throw InvalidInput("view planning: the working distance (" + fmt(distance) + " mm) must be well outside the femur's sphere (" +
                       fmt(in.femur_radius_mm) + " mm)");
  const Eigen::Vector3d current_dir = offset.normalized();
  const Eigen::Vector3d cap_axis = in.cap_axis.norm() > 1e-9 ? Eigen::Vector3d(in.cap_axis.normalized()) : current_dir;

  ViewPlanResult result;
  result.base_from_cam = base_from_cam;
  result.q_rad = in.q_rad;
  result.distance_mm = offset.norm();
  const bool current_free = coneIsFree(camera, in.femur_centre_mm, in.femur_radius_mm, in.obstacles, options.clearance_mm);
  // At the working distance, or nearer where the search would go if need be (after such a move).
  double nearest_mm = distance - 1.0;
  if (!options.nearer_fractions.empty())
    nearest_mm = std::min(nearest_mm, std::max(options.min_distance_mm, distance * options.nearer_fractions.back()) - 1.0);
  if (current_free && offset.norm() < distance + 1.0 && offset.norm() > nearest_mm) {
    result.status = ViewPlanStatus::already_free;
    result.message = "the current view is free";
    return result;
  }

  // Plain variables, not a structured binding: clang 14 (the fuzz build) cannot capture those in the lambda below.
  const std::pair<Eigen::Vector3d, Eigen::Vector3d> basis = basisAround(current_dir);
  const Eigen::Vector3d e1 = basis.first, e2 = basis.second;
  const Eigen::Matrix3d current_rotation = base_from_cam.rotationMatrix();
  const Eigen::Vector3d current_z = current_rotation.col(2);
  // Rings out to the far edge of the cap as seen from the current direction.
  const double cap_offset = std::acos(std::clamp(current_dir.dot(cap_axis), -1.0, 1.0));
  const int rings = static_cast<int>(std::ceil((options.max_cap_angle_rad + cap_offset) / options.angular_step_rad));
  // The views on the sphere of radius `at_mm`; counts into result.
  auto searchAt = [&](double at_mm) -> std::optional<ViewPlanResult> {
    for (int ring = 0; ring <= rings; ++ring) {
      const double polar = ring * options.angular_step_rad;
      if (polar > std::numbers::pi) break;
      const int count = ring == 0 ? 1 : std::max(6, static_cast<int>(std::round(2 * std::numbers::pi * std::sin(polar) / options.angular_step_rad)));
      std::optional<ViewPlanResult> best_in_ring;
      for (int k = 0; k < count; ++k) {
        const double azimuth = 2 * std::numbers::pi * k / count;
        const Eigen::Vector3d dir =
            (std::cos(polar) * current_dir + std::sin(polar) * (std::cos(azimuth) * e1 + std::sin(azimuth) * e2)).normalized();
        if (std::acos(std::clamp(dir.dot(cap_axis), -1.0, 1.0)) > options.max_cap_angle_rad + 1e-9) continue;
        ++result.candidates;
        const Eigen::Vector3d position = in.femur_centre_mm + at_mm * dir;
        if (!coneIsFree(position, in.femur_centre_mm, in.femur_radius_mm, in.obstacles, options.clearance_mm)) continue;
        ++result.free_candidates;
        // The least rotation that points the camera's z axis at the femur's centre, then the rolls to try.
        const Eigen::Vector3d z = -dir;
        const Eigen::Matrix3d aligned = Eigen::Quaterniond::FromTwoVectors(current_z, z).toRotationMatrix() * current_rotation;
        bool reached = false, arm_blocked = false;
        for (double roll : options.roll_offsets_rad) {
          const Eigen::Matrix3d r = Eigen::AngleAxisd(roll, z).toRotationMatrix() * aligned;
          const geometry::Rigid3 candidate(r, position);
          const IkResult ik = solveIk(arm, candidate * in.ee_from_cam.inverse(), in.q_rad, options.ik);
          if (!ik.converged()) continue;
          if (!armIsClear(arm, ik.q, in.ee_from_cam, in.obstacles, options.arm_radius_mm, options.clearance_mm)) {
            arm_blocked = true;  // another roll may fold the arm elsewhere
            continue;
          }
          reached = true;
          const double time = moveTime(arm, in.q_rad, ik.q);
          if (!best_in_ring || time < best_in_ring->move_time_s) {
            ViewPlanResult r2;
            r2.status = ViewPlanStatus::moved;
            r2.base_from_cam = candidate;
            r2.q_rad = ik.q;
            r2.distance_mm = at_mm;
            r2.view_change_rad = std::acos(std::clamp(dir.dot(current_dir), -1.0, 1.0));
            r2.camera_travel_mm = (position - camera).norm();
            r2.move_time_s = time;
            best_in_ring = r2;
          }
          break;  // the first roll that works is the least rotation for this view
        }
        if (!reached) ++result.unreachable_candidates;
        if (!reached && arm_blocked) ++result.arm_blocked_candidates;
      }
      if (best_in_ring) return best_in_ring;
    }
    return std::nullopt;
  };

  std::optional<ViewPlanResult> best = searchAt(distance);
  std::string nearer_note;
  bool tried_nearer = false;
  // Free views that the arm cannot reach at the working distance may be reachable nearer the femur (not when none
  // is free: nearer, the camera would pass the obstacle).
  for (double f : options.nearer_fractions) {
    if (best || result.free_candidates == 0) break;
    const double nearer = distance * f;
    if (nearer < options.min_distance_mm || !(nearer > in.femur_radius_mm * 1.05)) break;
    best = searchAt(nearer);
    tried_nearer = true;
    nearer_note = " at " + fmt(nearer, 0) + " mm (none reachable at " + fmt(distance, 0) + " mm)";
  }
  if (best) {
    best->candidates = result.candidates;
    best->free_candidates = result.free_candidates;
    best->unreachable_candidates = result.unreachable_candidates;
    best->arm_blocked_candidates = result.arm_blocked_candidates;
    best->message = "a free view " + fmt(best->view_change_rad / kDeg) + " deg away" + nearer_note + " (camera moves " +
                    fmt(best->camera_travel_mm) + " mm, about " + fmt(best->move_time_s, 2) + " s at full joint speed)";
    return *best;
  }
  result.status = ViewPlanStatus::no_reachable_view;
  if (result.free_candidates == 0)
    result.message = "no free view: every one of the " + std::to_string(result.candidates) + " views within " +
                     fmt(options.max_cap_angle_rad / kDeg) + " deg of the cap axis has an obstacle in its cone";
  else
    result.message = "no reachable view: " + std::to_string(result.free_candidates) + " of the " +
                     std::to_string(result.candidates) + " views" + (tried_nearer ? " (at the working distance and nearer)" : "") +
                     " are free, but the arm reaches none of them within its joint limits" +
                     (result.arm_blocked_candidates > 0
                          ? " (" + std::to_string(result.arm_blocked_candidates) + " only with the arm in an obstacle)"
                          : "");
  return result;
}

OcclusionAvoidance::OcclusionAvoidance(ArmModel arm, geometry::Rigid3 ee_from_cam, ViewPlanOptions options)
    : arm_(std::move(arm)), ee_from_cam_(ee_from_cam), options_(std::move(options)) {
  arm_.validate();
  options_.validate();
}

OcclusionAvoidance::Decision OcclusionAvoidance::update(const registration::ObstacleReport& report, const JointVector& q_rad,
                                                       const Eigen::Vector3d& femur_centre_mm, double femur_radius_mm) {
  std::vector<ObstacleSphere> obstacles;
  if (report.blocked())
    obstacles.push_back(obstacleFromReport(report, arm_.forward(q_rad) * ee_from_cam_, options_.report_obstacle_radius_mm));
  return update(obstacles, q_rad, femur_centre_mm, femur_radius_mm);
}

OcclusionAvoidance::Decision OcclusionAvoidance::update(const std::vector<ObstacleSphere>& obstacles, const JointVector& q_rad,
                                                       const Eigen::Vector3d& femur_centre_mm, double femur_radius_mm) {
  Decision decision;
  const geometry::Rigid3 base_from_cam = arm_.forward(q_rad) * ee_from_cam_;
  if (!view_set_) {
    view_set_ = true;
    working_distance_mm_ = (base_from_cam.translation() - femur_centre_mm).norm();
    cap_axis_ = (base_from_cam.translation() - femur_centre_mm).normalized();
  }
  if (obstacles.empty()) {
    no_view_.reset();
    if (!plan_) return decision;
    decision.plan = *plan_;
    if ((plan_->q_rad - q_rad).cwiseAbs().maxCoeff() < 1e-3) {  // arrived: the plan is done
      plan_.reset();
      planned_for_.reset();
    } else {
      decision.action = Action::keep_plan;  // finish the move: the view there was planned free
    }
    return decision;
  }
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const ObstacleSphere& o : obstacles) centroid += o.centre_mm;
  centroid /= static_cast<double>(obstacles.size());
  if (no_view_ && (centroid - no_view_for_).norm() <= options_.min_obstacle_move_mm &&
      (q_rad - no_view_q_).cwiseAbs().maxCoeff() < 1e-3) {
    decision.action = Action::no_reachable_view;
    decision.plan = *no_view_;
    return decision;
  }
  no_view_.reset();
  if (plan_ && planned_for_ && (centroid - *planned_for_).norm() <= options_.min_obstacle_move_mm &&
      coneIsFree(plan_->base_from_cam.translation(), femur_centre_mm, femur_radius_mm, obstacles, options_.clearance_mm)) {
    decision.action = Action::keep_plan;
    decision.plan = *plan_;
    return decision;
  }
  ViewPlanInput input;
  input.q_rad = q_rad;
  input.ee_from_cam = ee_from_cam_;
  input.femur_centre_mm = femur_centre_mm;
  input.femur_radius_mm = femur_radius_mm;
  input.working_distance_mm = working_distance_mm_;
  input.cap_axis = cap_axis_;
  input.obstacles = obstacles;
  ViewPlanResult plan = planView(arm_, input, options_);
  ++plans_made_;
  decision.plan = plan;
  switch (plan.status) {
    case ViewPlanStatus::moved:
      plan_ = plan;
      planned_for_ = centroid;
      decision.action = Action::new_plan;
      break;
    case ViewPlanStatus::already_free:
      // The obstacle is outside the cone as seen from here (the report's cone differs a little from ours).
      plan_.reset();
      planned_for_ = centroid;
      decision.action = Action::none;
      break;
    case ViewPlanStatus::no_reachable_view:
      plan_.reset();
      planned_for_.reset();
      no_view_ = plan;
      no_view_for_ = centroid;
      no_view_q_ = q_rad;
      decision.action = Action::no_reachable_view;
      break;
  }
  return decision;
}

}  // namespace hipnav::robot
