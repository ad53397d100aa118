// The tracker's warm start after the arm moved the camera. Equation (3) itself is tested against the registration
// of rendered depth frames and the simulator's truth (tests/core/registration/anchor_chain_test.cpp).
#include <gtest/gtest.h>

#include "robot/anchor.h"
#include "support/pose_matchers.h"

namespace hipnav::robot {
namespace {

constexpr double kDeg = M_PI / 180;

struct Rig {
  ArmModel arm = ArmModel::iiwa14R820();
  geometry::Rigid3 ee_from_cam = geometry::Rigid3::fromAxisAngle({0, 0, 0.3}, {0, 65, 90});
  geometry::Rigid3 base_from_femur = geometry::Rigid3::fromAxisAngle({0.3, 0.1, -0.4}, {650, 120, 80});
  JointVector start, goal;
  Rig() {
    start << 0, 35 * kDeg, 0, -75 * kDeg, 0, 50 * kDeg, 0;
    goal << 25 * kDeg, 45 * kDeg, -15 * kDeg, -60 * kDeg, 20 * kDeg, 60 * kDeg, 30 * kDeg;
  }
  // What the depth camera's registration reports at the arm's true joints: the femur in the camera frame.
  geometry::Rigid3 measuredCamFromFemur(const JointVector& q_true) const {
    return (arm.forward(q_true) * ee_from_cam).inverse() * base_from_femur;
  }
};

TEST(Anchor, WarmStartAfterTheCameraMoved) {
  const Rig rig;
  const geometry::Rigid3 before = rig.arm.forward(rig.start), after = rig.arm.forward(rig.goal);
  const geometry::Rigid3 warm = camFromFemurAfterMove(before, rig.measuredCamFromFemur(rig.start), after, rig.ee_from_cam);
  EXPECT_THAT(warm, testing::PoseNear(rig.measuredCamFromFemur(rig.goal), 1e-9, 1e-6));
}

}  // namespace
}  // namespace hipnav::robot
