// Equation (3) of the second seed against the simulator's truth: the robot-held depth camera is pushed 100 mm
// sideways by hand (a scenario push) while the femur lies still. The femur registered in each rendered depth frame,
// chained through the arm's joints at the frame's instant and the hand-eye transform, stays where the truth has it
// in the anchor frame; the measurement is the registration of what the camera saw, not the inverse of the chain.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>

#include "registration/femur_tracker.h"
#include "registration_fixture.h"
#include "robot/anchor.h"
#include "robot/arm_model.h"

namespace hipnav::registration {
namespace {

using testing::demoFemur;

sim::Scenario pushedCameraScenario(const std::filesystem::path& dir) {
  hipnav::testing::writeFile(dir / "pushed-camera.json", R"({"version": 1, "name": "pushed-camera", "seed": 3, "duration_s": 4,
    "tof": {"enabled": false}, "stereo": {"enabled": false}, "color_camera": {"enabled": false},
    "pv_camera": {"enabled": false}, "drill": {"enabled": false}, "depth_camera": {"distance_mm": 700, "rate_hz": 30},
    "robot": {"arm": true, "pushes": [{"start_s": 1.0, "duration_s": 1.0, "force_n": [10, 0, 0]}]}})");
  return sim::loadScenario(dir / "pushed-camera.json", hipnav::testing::sourceDir() / "resources").scenario;
}

TEST(AnchorChain, TheFemurStaysWhereTheTruthHasItWhileTheArmMovesTheCamera) {
  hipnav::testing::TempDir dir;
  const sim::Scenario s = pushedCameraScenario(dir.path());
  sim::OperatingRoom room(s);
  const robot::ArmModel arm = robot::ArmModel::iiwa14R820();
  auto baseFromEeAt = [&](double t) {
    const std::vector<double> q = room.armJoints(t);  // what the robot stream reports at t
    return arm.forward(Eigen::Map<const robot::JointVector>(q.data()));
  };
  TrackerOptions options;
  options.global.budget_on_thread_cpu = true;  // the first frame's global registration must not depend on load
  FemurTracker tracker(demoFemur().model, RoiSphere{{0, 0, 700}, testing::kRoiRadiusMm}, options);
  const sim::Truth start = room.truth(0);
  const geometry::Rigid3 anchor_from_base = start.world_from_anchor.inverse() * start.world_from_base;
  const Eigen::Vector3d entry = demoFemur().plan.plan.entry_mm;
  const double frame_s = 1.0 / s.depth_camera.rate_hz;
  double worst_mm = 0, stale_worst_mm = 0, camera_travel_mm = 0;
  int valid = 0;
  const int frames = 120;
  std::optional<geometry::Rigid3> base_from_cam_before;
  for (int k = 0; k < frames; ++k) {
    const double t = k * frame_s;
    const geometry::Rigid3 base_from_ee = baseFromEeAt(t);
    const geometry::Rigid3 base_from_cam = base_from_ee * s.robot.ee_from_cam;
    if (base_from_cam_before) tracker.cameraMoved(base_from_cam.inverse() * *base_from_cam_before);
    base_from_cam_before = base_from_cam;
    const TrackingResult r = tracker.update(room.renderDepth(static_cast<std::uint64_t>(k)));
    const sim::Truth truth = room.truth(t);
    camera_travel_mm = std::max(camera_travel_mm, (truth.world_from_cam.translation() - start.world_from_cam.translation()).norm());
    if (!r.pose_valid) continue;
    ++valid;
    const Eigen::Vector3d true_entry = truth.world_from_anchor.inverse() * truth.world_from_femur * entry;
    const geometry::Rigid3 anchored = robot::anchorFromFemur(anchor_from_base, base_from_ee, s.robot.ee_from_cam, r.cam_from_femur);
    worst_mm = std::max(worst_mm, (anchored * entry - true_entry).norm());
    // The same chain with the joint state of one camera frame before the image.
    if (k == 0) continue;
    const geometry::Rigid3 stale = robot::anchorFromFemur(anchor_from_base, baseFromEeAt(t - frame_s), s.robot.ee_from_cam, r.cam_from_femur);
    stale_worst_mm = std::max(stale_worst_mm, (stale * entry - true_entry).norm());
  }
  std::printf("camera moved %.0f mm; %d/%d frames tracked; the anchored entry %.3f mm from the truth at worst (a joint state "
              "one frame stale: %.2f mm)\n", camera_travel_mm, valid, frames, worst_mm, stale_worst_mm);
  EXPECT_GT(camera_travel_mm, 80);
  EXPECT_GE(valid, frames - 5);
  EXPECT_LT(worst_mm, 0.5);        // the registration's error at 700 mm (0.12 mm mean) and nothing of the chain's
  EXPECT_GT(stale_worst_mm, 1.5);  // the test sees a timing error in the chain
}

}  // namespace
}  // namespace hipnav::registration
