#include "navigation/view_keeper.h"

#include <algorithm>
#include <sstream>

#include "base/error.h"

namespace hipnav::navigation {
namespace {
constexpr double kSweepS = 2.0;                 // the time the camera has to find a free view (the target)
constexpr double kMaxVelocityGapS = 0.2;        // frames further apart give no speed
constexpr double kMaxObstacleSpeedMmS = 1500;   // a hand moves at most this fast
}  // namespace

ViewKeeper::ViewKeeper(std::shared_ptr<robot::RobotArm> arm, geometry::Rigid3 ee_from_cam, registration::ModelRegion femur_region)
    : arm_(std::move(arm)), ee_from_cam_(ee_from_cam), region_(femur_region),
      avoidance_(arm_ ? arm_->model() : robot::ArmModel::iiwa14R820(), ee_from_cam) {
  if (!arm_) throw InvalidInput("view keeper: no robot arm to move the camera");
  if (!(region_.radius_mm > 0)) throw InvalidInput("view keeper: the femur's bounding sphere has no radius");
}

std::optional<std::string> ViewKeeper::update(const CameraFemurView& view) {
  if (view.base_from_femur) base_from_femur_ = view.base_from_femur;
  using Action = robot::OcclusionAvoidance::Action;
  // Hand guiding: the surgeon moves the camera; the view they leave it at is the new working view.
  if (arm_->compliant()) {
    guided_ = true;
    last_action_ = Action::none;
    return std::nullopt;
  }
  if (guided_) {
    guided_ = false;
    avoidance_.resetWorkingView();
  }
  if (!base_from_femur_ || !view.base_from_cam || !view.result.obstacles) return std::nullopt;
  // The obstacle's own points (a forearm is long: one sphere at its centre would miss its ends), at most 100, and
  // where they will be over the next kSweepS at the speed their centroid moved between the last frames: a hand
  // passing through is avoided where it is going, not chased from frame to frame (chased, the view came free only
  // when the hand left, 2.3-3.0 s after it entered; avoided ahead, 0.3-1.7 s).
  std::vector<robot::ObstacleSphere> obstacles;
  const std::vector<Eigen::Vector3f>& points = view.result.obstacles->points_mm;
  const std::size_t step = std::max<std::size_t>(1, points.size() / 100);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < points.size(); i += step) {
    obstacles.push_back({*view.base_from_cam * points[i].cast<double>(), 0.0});
    centroid += obstacles.back().centre_mm;
  }
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  if (!obstacles.empty()) {
    centroid /= static_cast<double>(obstacles.size());
    const double dt = last_obstacle_ ? static_cast<double>(view.device_time_ns - last_obstacle_->device_time_ns) * 1e-9 : 0;
    if (dt > 0 && dt < kMaxVelocityGapS) {
      const Eigen::Vector3d seen = (centroid - last_obstacle_->centroid_mm) / dt;
      velocity = last_obstacle_->velocity_mm_s.isZero() ? seen : 0.5 * (seen + last_obstacle_->velocity_mm_s);
      if (velocity.norm() > kMaxObstacleSpeedMmS) velocity *= kMaxObstacleSpeedMmS / velocity.norm();  // a jump in the centroid, not motion
    }
    last_obstacle_ = ObstacleTrack{view.device_time_ns, centroid, velocity};
    const std::size_t seen = obstacles.size();
    for (double ahead : {kSweepS / 5, 2 * kSweepS / 5, 3 * kSweepS / 5, 4 * kSweepS / 5, kSweepS})
      for (std::size_t i = 0; i < seen && !velocity.isZero(); ++i) obstacles.push_back({obstacles[i].centre_mm + ahead * velocity, 0.0, true});
  } else {
    last_obstacle_.reset();
  }
  const robot::JointState arm = arm_->state();
  const robot::OcclusionAvoidance::Decision d =
      avoidance_.update(obstacles, arm.position_rad, *base_from_femur_ * region_.centre_mm, region_.radius_mm);
  const Action previous = last_action_;
  last_action_ = d.action;
  std::ostringstream line;
  line.precision(3);
  if (d.action == Action::new_plan) {
    const robot::CommandResult moved = arm_->moveToJoints(d.plan.q_rad);
    line << "view blocked by an obstacle: moving the camera " << d.plan.camera_travel_mm << " mm to a free view ("
         << d.plan.view_change_rad * 180 / 3.14159265358979323846 << " deg round the femur, about " << d.plan.move_time_s
         << " s)" << (moved.accepted ? "" : "; the arm refused: " + moved.message);
    return line.str();
  }
  if (d.action == Action::no_reachable_view && previous != Action::no_reachable_view) {
    if (arm_->compliant()) return std::nullopt;  // the surgeon took the camera meanwhile: a stop would end guiding
    arm_->stop();
    return "view blocked and no free view within reach: the arm stops; clear the view (" + d.plan.message + ")";
  }
  return std::nullopt;
}

}  // namespace hipnav::navigation
