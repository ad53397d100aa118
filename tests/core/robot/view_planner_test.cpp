// Occlusion avoidance: the cone test, the planned view (free, femur centred, reachable, least motion), re-planning
// when the obstacle moves, no reachable view said as such, and a simulated run where the arm moves there in time.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "base/error.h"
#include "robot/simulated_arm.h"
#include "robot/view_planner.h"
#include "support/pose_matchers.h"

namespace hipnav::robot {
namespace {

constexpr double kDeg = M_PI / 180;

// The arm holds the camera 400 mm above-ish the femur, looking straight at its centre.
struct Scene {
  ArmModel arm = ArmModel::iiwa14R820();
  JointVector q;
  geometry::Rigid3 ee_from_cam = geometry::Rigid3::fromAxisAngle({0, 0, 0.3}, {0, 65, 90});
  geometry::Rigid3 base_from_cam;
  Eigen::Vector3d femur = Eigen::Vector3d::Zero();
  double femur_radius_mm = 60;
  double distance_mm = 400;
  Scene() {
    q << 0, 35 * kDeg, 0, -75 * kDeg, 0, 50 * kDeg, 0;
    base_from_cam = arm.forward(q) * ee_from_cam;
    femur = base_from_cam * Eigen::Vector3d(0, 0, distance_mm);
  }
  Eigen::Vector3d alongView(double fraction, const Eigen::Vector3d& lateral_in_cam = Eigen::Vector3d::Zero()) const {
    return base_from_cam * (Eigen::Vector3d(0, 0, distance_mm * fraction) + lateral_in_cam);
  }
  ViewPlanInput input(std::vector<ObstacleSphere> obstacles) const {
    ViewPlanInput in;
    in.q_rad = q;
    in.ee_from_cam = ee_from_cam;
    in.femur_centre_mm = femur;
    in.femur_radius_mm = femur_radius_mm;
    in.obstacles = std::move(obstacles);
    return in;
  }
  // The report the registration would give for an obstacle at `point` (base frame), the camera at joints q_now.
  registration::ObstacleReport report(const Eigen::Vector3d& point, const JointVector& q_now) const {
    registration::ObstacleReport r;
    r.obstacle_points = 500;
    r.obstacle_centre_mm = (arm.forward(q_now) * ee_from_cam).inverse() * point;
    r.occluded_fraction = 0.3;
    return r;
  }
};

TEST(ViewPlanner, ConeTest) {
  const Eigen::Vector3d camera(0, 0, 0), femur(0, 0, 400);
  auto free = [&](const Eigen::Vector3d& c, double r) { return coneIsFree(camera, femur, 60, {{c, r}}, 10); };
  EXPECT_FALSE(free({0, 0, 200}, 0));     // on the axis
  EXPECT_FALSE(free({25, 0, 200}, 0));    // inside the cone (radius 30 mm at half way)
  EXPECT_FALSE(free({45, 0, 200}, 10));   // outside, but within radius + clearance
  EXPECT_TRUE(free({70, 0, 200}, 10));
  EXPECT_TRUE(free({0, 0, -100}, 20));    // behind the camera
  EXPECT_TRUE(free({0, 0, 450}, 20));     // behind the femur's centre: the femur hides it anyway
  EXPECT_FALSE(free({0, 25, -10}, 20));   // touching the camera
  EXPECT_TRUE(coneIsFree(camera, femur, 60, {}, 10));
}

TEST(ViewPlanner, FreeViewStaysPut) {
  const Scene s;
  const ViewPlanResult r = planView(s.arm, s.input({{s.alongView(0.5, {200, 0, 0}), 30}}));
  EXPECT_EQ(r.status, ViewPlanStatus::already_free);
  EXPECT_FALSE(r.needsMotion());
  EXPECT_NEAR((r.q_rad - s.q).norm(), 0, 1e-12);
}

TEST(ViewPlanner, BlockedViewMovesToTheNearestFreeReachableView) {
  const Scene s;
  const ObstacleSphere obstacle{s.alongView(0.5), 30};
  ViewPlanOptions options;
  const ViewPlanResult r = planView(s.arm, s.input({obstacle}), options);
  ASSERT_EQ(r.status, ViewPlanStatus::moved) << r.message;
  // Reachable: the joints give the view, within the limits.
  EXPECT_TRUE(s.arm.withinLimits(r.q_rad));
  EXPECT_THAT(s.arm.forward(r.q_rad) * s.ee_from_cam, testing::PoseNear(r.base_from_cam, 0.01 * kDeg, 0.05));
  // The femur centred: the camera's z axis through its centre, at the working distance.
  const Eigen::Vector3d femur_in_cam = r.base_from_cam.inverse() * s.femur;
  EXPECT_NEAR(femur_in_cam.head<2>().norm(), 0, 1e-6);
  EXPECT_NEAR(femur_in_cam.z(), s.distance_mm, 1e-6);
  // The cone free of the obstacle.
  EXPECT_TRUE(coneIsFree(r.base_from_cam.translation(), s.femur, s.femur_radius_mm, {obstacle}, options.clearance_mm));
  // The least motion: the view turns by at least what clears the obstacle seen from the femur, and by no more than
  // that plus the cone's half angle and one ring of candidates.
  const double clear = std::asin((obstacle.radius_mm + options.clearance_mm) / (obstacle.centre_mm - s.femur).norm());
  const double cone = std::asin(s.femur_radius_mm / s.distance_mm);
  EXPECT_GT(r.view_change_rad, clear);
  EXPECT_LT(r.view_change_rad, clear + cone + options.angular_step_rad + 1e-9);
  EXPECT_GT(r.free_candidates, 0);
  EXPECT_NE(r.message.find("free view"), std::string::npos);
}

// The arm's links as capsules: an obstacle at the elbow of the view planned around a first obstacle makes the
// planner take another view, one whose joints keep the arm clear of both.
TEST(ViewPlanner, AViewThatPutsTheArmIntoAnObstacleIsNotTaken) {
  const Scene s;
  const ObstacleSphere in_view{s.alongView(0.5), 30};
  const ViewPlanOptions options;
  const ViewPlanResult first = planView(s.arm, s.input({in_view}), options);
  ASSERT_EQ(first.status, ViewPlanStatus::moved) << first.message;
  EXPECT_TRUE(armIsClear(s.arm, first.q_rad, s.ee_from_cam, {in_view}, options.arm_radius_mm, options.clearance_mm));
  const Eigen::Vector3d elbow = s.arm.linkPoses(first.q_rad)[3].translation();
  const ObstacleSphere at_elbow{elbow, 30};
  EXPECT_FALSE(armIsClear(s.arm, first.q_rad, s.ee_from_cam, {at_elbow}, options.arm_radius_mm, options.clearance_mm));
  // A point 90 mm beside the forearm's middle is within its capsule (80 mm + 15 mm clearance); 400 mm above the
  // elbow, clear.
  const Eigen::Vector3d wrist = s.arm.linkPoses(first.q_rad)[5].translation();
  const Eigen::Vector3d beside = (wrist - elbow).cross(Eigen::Vector3d::UnitX()).normalized();
  EXPECT_FALSE(armIsClear(s.arm, first.q_rad, s.ee_from_cam, {{0.5 * (elbow + wrist) + 90 * beside, 0}}, 80, 15));
  EXPECT_TRUE(armIsClear(s.arm, first.q_rad, s.ee_from_cam, {{0.5 * (elbow + wrist) + 90 * beside, 0}}, 70, 15));
  EXPECT_TRUE(armIsClear(s.arm, first.q_rad, s.ee_from_cam, {{elbow + Eigen::Vector3d(0, 0, 400), 0}}, 80, 15));
  // Where the obstacle is predicted to go keeps the cone free, not the arm's pose.
  EXPECT_TRUE(armIsClear(s.arm, first.q_rad, s.ee_from_cam, {{elbow, 30, true}}, options.arm_radius_mm, options.clearance_mm));
  // The camera's own capsule counts too (flange to camera centre).
  const Eigen::Vector3d camera = (s.arm.forward(first.q_rad) * s.ee_from_cam).translation();
  EXPECT_FALSE(armIsClear(s.arm, first.q_rad, s.ee_from_cam, {{camera, 10}}, 80, 15));

  const ViewPlanResult second = planView(s.arm, s.input({in_view, at_elbow}), options);
  ASSERT_EQ(second.status, ViewPlanStatus::moved) << second.message;
  EXPECT_GT(second.arm_blocked_candidates, 0);
  EXPECT_TRUE(armIsClear(s.arm, second.q_rad, s.ee_from_cam, {in_view, at_elbow}, options.arm_radius_mm, options.clearance_mm));
  EXPECT_TRUE(coneIsFree(second.base_from_cam.translation(), s.femur, s.femur_radius_mm, {in_view, at_elbow}, options.clearance_mm));
  EXPECT_GT((second.q_rad - first.q_rad).norm(), 1e-3);
}

TEST(ViewPlanner, ObstaclePointsWorkAsWellAsSpheres) {
  const Scene s;
  std::vector<ObstacleSphere> points;
  for (int i = -3; i <= 3; ++i)
    for (int j = -3; j <= 3; ++j) points.push_back({s.alongView(0.45, {8.0 * i, 8.0 * j, 0}), 0});
  const ViewPlanResult r = planView(s.arm, s.input(points));
  ASSERT_EQ(r.status, ViewPlanStatus::moved) << r.message;
  EXPECT_TRUE(coneIsFree(r.base_from_cam.translation(), s.femur, s.femur_radius_mm, points, ViewPlanOptions{}.clearance_mm));
}

TEST(ViewPlanner, NoFreeViewIsSaid) {
  const Scene s;
  ViewPlanOptions options;
  options.max_cap_angle_rad = 25 * kDeg;
  // A wide obstacle over the femur: every view within 25 deg of the current one passes through it.
  const ViewPlanResult r = planView(s.arm, s.input({{s.alongView(0.6), 150}}), options);
  EXPECT_EQ(r.status, ViewPlanStatus::no_reachable_view);
  EXPECT_EQ(r.free_candidates, 0);
  EXPECT_THAT(r.message, ::testing::HasSubstr("no free view"));
  EXPECT_NEAR((r.q_rad - s.q).norm(), 0, 1e-12);  // stays where it is
}

TEST(ViewPlanner, NoReachableViewIsSaid) {
  const Scene s;
  ViewPlanOptions options;
  options.max_cap_angle_rad = 50 * kDeg;
  options.angular_step_rad = 10 * kDeg;
  ViewPlanInput in = s.input({{s.alongView(0.5), 10}});
  in.working_distance_mm = 1600;  // free views exist, but 1.6 m out from the femur: beyond the arm's reach
  options.min_distance_mm = 1300;  // and at 0.85 of it (1360 mm); 0.7 would be nearer than this
  const ViewPlanResult r = planView(s.arm, in, options);
  EXPECT_EQ(r.status, ViewPlanStatus::no_reachable_view);
  EXPECT_GT(r.free_candidates, 0);
  EXPECT_EQ(r.unreachable_candidates, r.free_candidates);
  EXPECT_THAT(r.message, ::testing::HasSubstr("no reachable view"));
  EXPECT_THAT(r.message, ::testing::HasSubstr("(at the working distance and nearer)"));
}

// Free views at 1.3 m from the femur are all beyond the arm's reach; 0.85 of that (1105 mm) has reachable ones.
TEST(ViewPlanner, FreeViewsOutOfReachAreTriedNearerTheFemur) {
  const Scene s;
  const ObstacleSphere obstacle{s.alongView(0.5), 30};
  ViewPlanInput in = s.input({obstacle});
  in.working_distance_mm = 1300;
  ViewPlanOptions only_there;
  only_there.nearer_fractions = {};
  const ViewPlanResult there = planView(s.arm, in, only_there);
  ASSERT_EQ(there.status, ViewPlanStatus::no_reachable_view) << there.message;
  ASSERT_GT(there.free_candidates, 0);

  const ViewPlanResult r = planView(s.arm, in);
  ASSERT_EQ(r.status, ViewPlanStatus::moved) << r.message;
  EXPECT_NEAR(r.distance_mm, 0.85 * 1300, 1e-9);
  EXPECT_TRUE(s.arm.withinLimits(r.q_rad));
  EXPECT_THAT(s.arm.forward(r.q_rad) * s.ee_from_cam, testing::PoseNear(r.base_from_cam, 0.01 * kDeg, 0.05));
  const Eigen::Vector3d femur_in_cam = r.base_from_cam.inverse() * s.femur;
  EXPECT_NEAR(femur_in_cam.head<2>().norm(), 0, 1e-6);
  EXPECT_NEAR(femur_in_cam.z(), 1105, 1e-6);
  EXPECT_TRUE(coneIsFree(r.base_from_cam.translation(), s.femur, s.femur_radius_mm, {obstacle}, ViewPlanOptions{}.clearance_mm));
  EXPECT_THAT(r.message, ::testing::HasSubstr("at 1105 mm (none reachable at 1300 mm)"));
  // Once there, the view is free as it is: not moved again (nor back out of reach).
  ViewPlanInput arrived = in;
  arrived.q_rad = r.q_rad;
  EXPECT_EQ(planView(s.arm, arrived).status, ViewPlanStatus::already_free);

  // Never nearer than the depth camera's near range.
  ViewPlanOptions near_range;
  near_range.min_distance_mm = 1200;
  const ViewPlanResult kept_out = planView(s.arm, in, near_range);
  EXPECT_EQ(kept_out.status, ViewPlanStatus::no_reachable_view);
  EXPECT_THAT(kept_out.message, ::testing::Not(::testing::HasSubstr("nearer")));
  // Bad fractions are refused.
  ViewPlanOptions bad;
  bad.nearer_fractions = {1.2};
  EXPECT_THROW(planView(s.arm, in, bad), InvalidInput);
  bad.nearer_fractions = {0.7, 0.85};  // must decrease
  EXPECT_THROW(planView(s.arm, in, bad), InvalidInput);
}

TEST(ViewPlanner, BadInputThrows) {
  const Scene s;
  ViewPlanInput in = s.input({});
  in.working_distance_mm = 30;  // inside the femur's sphere
  EXPECT_THROW(planView(s.arm, in), InvalidInput);
  ViewPlanOptions options;
  options.angular_step_rad = 0;
  EXPECT_THROW(options.validate(), InvalidInput);
}

TEST(OcclusionAvoidance, PlansKeepsTheplanAndReplansWhenTheObstacleMoves) {
  const Scene s;
  OcclusionAvoidance avoidance(s.arm, s.ee_from_cam);
  // Free: nothing to do.
  EXPECT_EQ(avoidance.update(registration::ObstacleReport{}, s.q, s.femur, s.femur_radius_mm).action, OcclusionAvoidance::Action::none);
  // A hand enters the cone.
  const Eigen::Vector3d hand = s.alongView(0.5);
  const auto first = avoidance.update(s.report(hand, s.q), s.q, s.femur, s.femur_radius_mm);
  ASSERT_EQ(first.action, OcclusionAvoidance::Action::new_plan) << first.plan.message;
  // The same hand, seen again (from the same pose, then from part way along the move): the plan stands.
  EXPECT_EQ(avoidance.update(s.report(hand, s.q), s.q, s.femur, s.femur_radius_mm).action,
            OcclusionAvoidance::Action::keep_plan);
  const JointVector halfway = 0.5 * (s.q + first.plan.q_rad);
  EXPECT_EQ(avoidance.update(s.report(hand + Eigen::Vector3d(5, 0, 0), halfway), halfway, s.femur, s.femur_radius_mm).action,
            OcclusionAvoidance::Action::keep_plan);
  EXPECT_EQ(avoidance.plansMade(), 1);
  // The hand moves into the planned view's cone: a new plan, free of it where it is now.
  const Eigen::Vector3d moved_hand = s.femur + 0.5 * (first.plan.base_from_cam.translation() - s.femur);
  const auto second = avoidance.update(s.report(moved_hand, halfway), halfway, s.femur, s.femur_radius_mm);
  ASSERT_EQ(second.action, OcclusionAvoidance::Action::new_plan) << second.plan.message;
  EXPECT_EQ(avoidance.plansMade(), 2);
  EXPECT_TRUE(coneIsFree(second.plan.base_from_cam.translation(), s.femur, s.femur_radius_mm,
                         {{moved_hand, ViewPlanOptions{}.report_obstacle_radius_mm}}, ViewPlanOptions{}.clearance_mm));
  EXPECT_GT(geometry::translationDistance(second.plan.base_from_cam, first.plan.base_from_cam), 20);
  // Still on the working sphere.
  EXPECT_NEAR((second.plan.base_from_cam.translation() - s.femur).norm(), s.distance_mm, 1e-6);
  // Arrived and clear: done.
  EXPECT_EQ(avoidance.update(registration::ObstacleReport{}, second.plan.q_rad, s.femur, s.femur_radius_mm).action, OcclusionAvoidance::Action::none);
  EXPECT_FALSE(avoidance.activePlan().has_value());
}

// After the camera was placed by hand the old plan (made from where the camera was) is dropped: the next blocked
// view is planned from the new pose.
TEST(OcclusionAvoidance, ANewWorkingViewDropsThePlan) {
  const Scene s;
  OcclusionAvoidance avoidance(s.arm, s.ee_from_cam);
  const Eigen::Vector3d hand = s.alongView(0.5);
  ASSERT_EQ(avoidance.update(s.report(hand, s.q), s.q, s.femur, s.femur_radius_mm).action, OcclusionAvoidance::Action::new_plan);
  ASSERT_TRUE(avoidance.activePlan().has_value());
  avoidance.resetWorkingView();
  EXPECT_FALSE(avoidance.activePlan().has_value());
  EXPECT_EQ(avoidance.update(s.report(hand, s.q), s.q, s.femur, s.femur_radius_mm).action, OcclusionAvoidance::Action::new_plan);
  EXPECT_EQ(avoidance.plansMade(), 2);
}

TEST(OcclusionAvoidance, SaysWhenNoViewIsReachable) {
  const Scene s;
  ViewPlanOptions options;
  options.max_cap_angle_rad = 25 * kDeg;
  options.report_obstacle_radius_mm = 150;
  OcclusionAvoidance avoidance(s.arm, s.ee_from_cam, options);
  const auto d = avoidance.update(s.report(s.alongView(0.6), s.q), s.q, s.femur, s.femur_radius_mm);
  EXPECT_EQ(d.action, OcclusionAvoidance::Action::no_reachable_view);
  EXPECT_THAT(d.plan.message, ::testing::HasSubstr("no free view"));
  // The same obstacle and joints on the next frames: said again without searching again; searched once it moved.
  const int plans = avoidance.plansMade();
  const auto again = avoidance.update(s.report(s.alongView(0.6, {5, 0, 0}), s.q), s.q, s.femur, s.femur_radius_mm);
  EXPECT_EQ(again.action, OcclusionAvoidance::Action::no_reachable_view);
  EXPECT_EQ(avoidance.plansMade(), plans);
  avoidance.update(s.report(s.alongView(0.6, {40, 0, 0}), s.q), s.q, s.femur, s.femur_radius_mm);
  EXPECT_EQ(avoidance.plansMade(), plans + 1);
}

// The 'Author + Obstacle' timing on the arm alone: an occluder enters the cone, the arm (at half its joint
// speed) reaches the free view within 2 s, and the cone from where it ends is free.
TEST(OcclusionAvoidance, SimulatedArmReachesTheFreeViewWithinTwoSeconds) {
  const Scene s;
  SimulatedArm arm(s.arm, s.q);
  OcclusionAvoidance avoidance(s.arm, s.ee_from_cam);
  const Eigen::Vector3d hand = s.alongView(0.5, {10, -5, 0});
  double t = 0;
  bool arrived = false;
  for (; t < 3.0 && !arrived; t += 1.0 / 30) {  // a depth frame every 33 ms
    const JointVector q = arm.state().position_rad;
    const Eigen::Vector3d cam = (s.arm.forward(q) * s.ee_from_cam).translation();
    const bool blocked = !coneIsFree(cam, s.femur, s.femur_radius_mm, {{hand, 30}}, 0);
    const auto d = avoidance.update(blocked ? s.report(hand, q) : registration::ObstacleReport{}, q, s.femur, s.femur_radius_mm);
    if (d.action == OcclusionAvoidance::Action::new_plan) {
      ASSERT_TRUE(arm.moveToJoints(d.plan.q_rad).accepted);
    }
    arm.step(1.0 / 30);
    arrived = t > 0.1 && arm.state().goal_reached && !avoidance.activePlan();
  }
  EXPECT_TRUE(arrived);
  std::cout << "occlusion avoidance: free view reached after " << t << " s\n";
  EXPECT_LT(t, 2.0);
  const Eigen::Vector3d cam = (s.arm.forward(arm.state().position_rad) * s.ee_from_cam).translation();
  EXPECT_TRUE(coneIsFree(cam, s.femur, s.femur_radius_mm, {{hand, 30}}, 0));
  EXPECT_EQ(avoidance.plansMade(), 1);
}

}  // namespace
}  // namespace hipnav::robot
