// The simulator's depth camera on the simulated arm: 'Author + Obstacle' (register-occluded-robot.json), where a
// hand crosses the view and the arm keeps the cone free; the still camera of every other scenario; hand guiding
// (a scenario's pushes, the workstation's live arm).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "robot/arm_model.h"
#include "sim/live_arm.h"
#include "sim/operating_room.h"
#include "support/temp_dir.h"
#include "support/pose_matchers.h"

namespace hipnav::sim {
namespace {

using Rigid3Pose = geometry::Rigid3;

const std::filesystem::path kSource = HIPNAV_SOURCE_DIR;

TEST(SimulatedArmInTheRoom, HandCrossingTheViewIsAvoided) {
  OperatingRoom room(loadScenario(kSource / "resources/scenarios/register-occluded-robot.json", kSource / "resources").scenario);
  const robot::ArmModel arm = robot::ArmModel::iiwa14R820();
  const Truth start = room.truth(0);
  const Eigen::Vector3d head0 = start.world_from_femur * OperatingRoom::femoralHeadInFemur();
  const double working_distance = (start.world_from_cam.translation() - head0).norm();
  EXPECT_NEAR(working_distance, 700, 6.0);  // the femur's gentle motion is not at its origin at t = 0
  double blocked_s = 0, moving_from = -1, rest_at = -1;
  for (double t = 0; t < 10; t += 1.0 / 30) {
    const Truth now = room.truth(t);
    // The robot stream: its joints give its flange pose, and the camera sits on the flange.
    const std::vector<double> q = room.armJoints(t);
    ASSERT_EQ(q.size(), 7u);
    const robot::JointVector joints = Eigen::Map<const robot::JointVector>(q.data());
    ASSERT_TRUE(arm.withinLimits(joints));
    EXPECT_THAT(now.world_from_base * arm.forward(joints), testing::PoseNear(now.world_from_ee, 1e-9, 1e-6));
    // The femur centred at the working distance whenever the arm is at rest (within the femur's gentle 5 mm
    // motion), and well inside the camera's field of view (+-29 deg) while it moves.
    const Eigen::Vector3d head_in_cam = now.world_from_cam.inverse() * (now.world_from_femur * OperatingRoom::femoralHeadInFemur());
    const std::vector<double> before = room.armJoints(t - 1.0 / 30);
    const bool at_rest = (joints - Eigen::Map<const robot::JointVector>(before.data())).cwiseAbs().maxCoeff() < 1e-9;
    if (!at_rest && moving_from < 0) moving_from = t;
    if (at_rest && moving_from >= 0 && rest_at < 0) rest_at = t;
    if (at_rest) {
      EXPECT_LT(head_in_cam.head<2>().norm(), 12.0) << "t " << t;
      EXPECT_NEAR(head_in_cam.z(), working_distance, 12.0) << "t " << t;
    } else {
      EXPECT_LT(std::atan2(head_in_cam.head<2>().norm(), head_in_cam.z()), 10 * M_PI / 180) << "t " << t;
    }
    if (t < 4) {
      EXPECT_THAT(now.world_from_cam, testing::PoseNear(start.world_from_cam, 1e-9, 1e-6));  // still before the hand
    }
    if (now.cone_blocked) blocked_s += 1.0 / 30;
  }
  std::cout << "register-occluded-robot: the arm moves from " << moving_from << " s to " << rest_at << " s; the cone to the head "
            << "is blocked for " << blocked_s << " s in all\n";
  // The hand is in the room from 4 to 7 s, crossing the view: the arm reacts as it nears the cone, follows it
  // (re-planning as it moves) and is at rest again once it has gone.
  ASSERT_GE(moving_from, 4.0);
  ASSERT_GT(rest_at, moving_from);
  EXPECT_LT(rest_at, 8.0);
  // The still camera's cone is blocked for about 2 s (the next test); this one's hardly at all.
  EXPECT_LT(blocked_s, 0.3);
  // The camera moved to do it.
  EXPECT_GT(geometry::translationDistance(room.truth(9.9).world_from_cam, start.world_from_cam), 50);
}

TEST(SimulatedArmInTheRoom, WithoutTheArmTheCameraIsStillAndTheStreamHasNoJoints) {
  OperatingRoom room(loadScenario(kSource / "resources/scenarios/register-occluded.json", kSource / "resources").scenario);
  const Truth start = room.truth(0);
  double blocked_s = 0;
  for (double t = 0; t < 10; t += 1.0 / 30) {
    EXPECT_THAT(room.truth(t).world_from_cam, testing::PoseNear(start.world_from_cam, 0, 0));
    if (room.truth(t).cone_blocked) blocked_s += 1.0 / 30;
  }
  std::cout << "register-occluded (still camera): the cone to the head is blocked for " << blocked_s << " s\n";
  EXPECT_GT(blocked_s, 1.0);  // the hand does block the still camera
  EXPECT_TRUE(room.armJoints(5).empty());
  EXPECT_TRUE(room.renderRobot(3).joint_positions_rad.empty());
}


// The camera (cam frame) at t: where it is and how it points.
Rigid3Pose cameraAt(OperatingRoom& room, double t) { return room.truth(t).world_from_cam; }

// Stage 1 by hand: the surgeon pushes the camera 10 N to its right for 1 s; the arm yields (about 100 mm/s,
// the admittance's damping) and holds where it was left.
TEST(SimulatedArmInTheRoom, AScenariosPushMovesTheCameraAlongItsAxisAndTheArmHoldsAfter) {
  testing::TempDir dir;
  testing::writeFile(dir / "push.json", R"({"version": 1, "name": "push", "duration_s": 4,
    "robot": {"arm": true, "pushes": [{"start_s": 1.0, "duration_s": 1.0, "force_n": [10, 0, 0]}]}})");
  OperatingRoom room(loadScenario(dir / "push.json", kSource / "resources").scenario);
  const Rigid3Pose before = cameraAt(room, 0.9), after = cameraAt(room, 3.0);
  EXPECT_LT((cameraAt(room, 0.0).translation() - before.translation()).norm(), 1e-6) << "still before the push";
  const Eigen::Vector3d moved = after.translation() - before.translation();
  const Eigen::Vector3d right = before.rotation() * Eigen::Vector3d::UnitX();
  EXPECT_NEAR(moved.dot(right), 100, 15) << "10 N over the 100 N s/m damping for 1 s";
  EXPECT_LT((moved - moved.dot(right) * right).norm(), 5.0) << "along the push only";
  EXPECT_LT((cameraAt(room, 3.9).translation() - after.translation()).norm(), 1e-6) << "held after it settled";
}

TEST(SimulatedArmInTheRoom, ThePushesOfAScenarioAreChecked) {
  testing::TempDir dir;
  auto refusal = [&](const std::string& robot) {
    testing::writeFile(dir / "bad.json", R"({"version": 1, "name": "bad", "robot": )" + robot + "}");
    try {
      loadScenario(dir / "bad.json", kSource / "resources");
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_THAT(refusal(R"({"pushes": [{"force_n": [5, 0, 0]}]})"), ::testing::HasSubstr("needs the arm"));
  EXPECT_THAT(refusal(R"({"arm": true, "pushes": [{"force_n": [500, 0, 0]}]})"), ::testing::HasSubstr("robot.pushes[0].force_n"));
  EXPECT_THAT(refusal(R"({"arm": true, "pushes": [{"duration_s": -1}]})"), ::testing::HasSubstr("duration_s"));
}

// The workstation's live arm: a hand's wrench (the window's drag) moves it only while compliant; the scenario's
// pushes switch compliance on and off by themselves.
TEST(LiveArm, AHandsWrenchMovesTheCompliantArmOnlyAndListenersMayCallBack) {
  robot::ArmModel model = robot::ArmModel::iiwa14R820();
  robot::JointVector q0;
  q0 << 0, 0.5, 0, -1.2, 0, 0.9, 0;
  LiveArm arm(model, q0, {});
  int calls = 0;
  double last_time_s = -1, largest_step_s = 0;
  arm.addStateListener([&](const robot::JointState& state) {
    ++calls;
    if (last_time_s >= 0) largest_step_s = std::max(largest_step_s, state.time_s - last_time_s);
    EXPECT_GT(state.time_s, last_time_s) << "in time order, each once";
    last_time_s = state.time_s;
    (void)arm.state();  // calling back from a listener must not deadlock
  });
  const Eigen::Vector3d start = model.forward(arm.jointsAt(0)).translation();
  // The hand pushes 10 N along y, renewed every 0.1 s as the window's drag does.
  auto pushFor = [&](double from_s, double to_s) {
    for (double t = from_s; t < to_s - 1e-9; t += 0.1) {
      arm.setExternalWrench({Eigen::Vector3d(0, 10, 0), Eigen::Vector3d::Zero()});
      arm.jointsAt(t + 0.1);
    }
  };
  pushFor(0, 0.5);
  EXPECT_LT((model.forward(arm.jointsAt(0.5)).translation() - start).norm(), 1e-9) << "holding: the push is not felt";
  ASSERT_TRUE(arm.setCompliant(true).accepted);
  pushFor(0.5, 1.5);
  const Eigen::Vector3d moved = model.forward(arm.jointsAt(1.5)).translation() - start;
  EXPECT_NEAR(moved.y(), 100, 15);
  EXPECT_FALSE(arm.moveToJoints(q0).accepted) << "no commands while the surgeon guides it";
  arm.setExternalWrench({});
  arm.setCompliant(false);
  const Eigen::Vector3d held = model.forward(arm.jointsAt(2.0)).translation();
  EXPECT_LT((model.forward(arm.jointsAt(3.0)).translation() - held).norm(), 1e-6);

  // The hand's wrench is a dead man's switch: not renewed, it lapses after 0.15 s.
  arm.setCompliant(true);
  arm.setExternalWrench({Eigen::Vector3d(0, 10, 0), Eigen::Vector3d::Zero()});
  const Eigen::Vector3d before_lapse = model.forward(arm.jointsAt(3.5)).translation();
  const Eigen::Vector3d lapsed = model.forward(arm.jointsAt(4.5)).translation();
  EXPECT_LT((lapsed - before_lapse).norm(), 0.15 * 100 + 5) << "at most 0.15 s of 100 mm/s";
  EXPECT_LT((model.forward(arm.jointsAt(5.5)).translation() - lapsed).norm(), 1e-3) << "still once it lapsed";
  // Every 5 ms step's state reached the listener, though jointsAt stepped up to 0.5 s at a time.
  EXPECT_EQ(calls, 1100);
  EXPECT_NEAR(largest_step_s, 0.005, 1e-9);
}

// A scenario's push on a camera mounted turned on the flange: along the camera's x axis, compliant while it acts
// and settles, then holding; a stop during the push wins.
TEST(LiveArm, AScenariosPushActsAlongTheCameraAndAStopDuringItWins) {
  robot::ArmModel model = robot::ArmModel::iiwa14R820();
  robot::JointVector q0;
  q0 << 0, 0.5, 0, -1.2, 0, 0.9, 0;
  const Rigid3Pose ee_from_cam = Rigid3Pose::fromAxisAngle(Eigen::Vector3d(0, 0, 1.2), Eigen::Vector3d(40, 0, 90));
  const ArmPush push{0.5, 0.5, Eigen::Vector3d(10, 0, 0), Eigen::Vector3d::Zero()};
  LiveArm pushed(model, q0, {}, {push}, ee_from_cam);
  const Eigen::Vector3d start = model.forward(q0).translation();
  pushed.jointsAt(0.6);
  EXPECT_TRUE(pushed.compliant());
  pushed.jointsAt(1.6);
  EXPECT_FALSE(pushed.compliant()) << "holding once the push has settled";
  const Eigen::Vector3d camera_x = (model.forward(q0) * ee_from_cam).rotation() * Eigen::Vector3d::UnitX();
  const Eigen::Vector3d moved = model.forward(pushed.jointsAt(2.0)).translation() - start;
  EXPECT_NEAR(moved.dot(camera_x), 50, 10) << "10 N for 0.5 s along the camera's x";
  EXPECT_LT((moved - moved.dot(camera_x) * camera_x).norm(), 5.0);

  LiveArm stopped(model, q0, {}, {push}, ee_from_cam);
  stopped.jointsAt(0.7);
  ASSERT_TRUE(stopped.compliant());
  stopped.stop();
  stopped.jointsAt(0.9);
  EXPECT_FALSE(stopped.compliant()) << "the push under way does not undo the stop";
  const Eigen::Vector3d at_stop = model.forward(stopped.jointsAt(1.0)).translation();
  EXPECT_LT((model.forward(stopped.jointsAt(2.0)).translation() - at_stop).norm(), 1e-3);
}

}  // namespace
}  // namespace hipnav::sim
