// The seed's frame equations against the simulator's ground truth: exactly with true inputs, and within the
// trackers' accuracy with marker poses detected in rendered frames.
#include "guidance/frame_chain.h"

#include <gtest/gtest.h>

#include <cstdio>

#include "geometry/frame_graph.h"
#include "navigation/calibration.h"
#include "plan/plan.h"
#include "sim/operating_room.h"
#include "support/pose_matchers.h"
#include "support/temp_dir.h"
#include "tracking/fiducial/apriltag_detector.h"
#include "tracking/fiducial/marker_pose.h"

namespace hipnav::guidance {
namespace {

using hipnav::testing::PoseNear;
using hipnav::testing::sourceDir;
constexpr double kDeg = 3.14159265358979323846 / 180;

sim::Scenario scenario() {
  sim::Scenario s = sim::defaultScenario(sourceDir() / "resources");
  s.headset.glance_marker2_s = 1.0;  // the headset looks at marker2 first, then at the site
  return s;
}

Rigid3 between(const Rigid3& world_from_a, const Rigid3& world_from_b) { return world_from_a.inverse() * world_from_b; }

// A marker's pose in a rendered frame, detected at full resolution; a frame where it is not ok fails the test.
struct MarkerDetector {
  tracking::fiducial::AprilTagDetector detector{[] {
    tracking::fiducial::AprilTagDetectorOptions options;
    options.quad_decimate = 1;
    return options;
  }()};
  Rigid3 operator()(const sensors::ColorFrame& frame, const model::MarkerDefinition& marker) {
    const auto pose = tracking::fiducial::estimateMarkerPose(detector.detect(frame.rgb), marker, frame.intrinsics);
    EXPECT_EQ(pose.status, tracking::fiducial::MarkerStatus::ok) << marker.name << ": " << pose.reason;
    return pose.cam_from_marker;
  }
};

// A point in the headset's pv camera image (ideal pinhole, pixels) from the camera's pose in the frame of the point.
Eigen::Vector2d pixelOf(const sensors::PinholeIntrinsics& k, const Rigid3& pv_from_frame, const Eigen::Vector3d& p) {
  const Eigen::Vector3d c = pv_from_frame * p;
  return {k.fx * c.x() / c.z() + k.cx, k.fy * c.y() / c.z() + k.cy};
}

// The lab's calibration of the default rig: the factory's (published) with the procedures' results over it.
sim::RigCalibration labCalibration(const sim::OperatingRoom& room) {
  sim::RigCalibration rig = room.publishedCalibration();
  const navigation::RigCalibrationUpdate lab = navigation::loadRigCalibrationUpdate(sourceDir() / "resources/rig/lab-tof.json");
  rig.cam_from_cam_rgb = lab.poses.at("cam_from_cam_rgb");
  rig.holo_from_pv = lab.poses.at("holo_from_pv");
  return rig;
}

// The arrow where the headset's camera sees the truth: the planned entry (on the femur) and the drill tip, chained
// from marker poses detected in the rendered pv and cam_rgb frames with the lab's rig calibration, projected into
// the pv image through the calibration on file; against the true entry and tip projected with the simulator's true
// pv pose and intrinsics (which no equation under test computes). In pixels, as the wearer sees the overlay, and as
// mm across the line of sight at the point's distance: a chain with an inverted, missing or swapped link (cam_rgb
// for cam, the cube's offset, holo_from_pv) is off by tens of mm.
TEST(FrameChain, TheArrowLandsWhereTheHeadsetCameraSeesTheTruth) {
  const sim::Scenario s = scenario();
  sim::OperatingRoom room(s);
  const sim::RigCalibration on_file = labCalibration(room);
  const sim::RigCalibration& truth_rig = room.trueCalibration();
  MarkerDetector detect;
  const plan::Plan plan = plan::loadPlan(sourceDir() / "plans/demo.plan.json", {.check_model = false}).plan;
  for (const std::uint64_t sequence : {240u, 270u, 300u}) {  // the headset looks at the site, the drill near the entry
    const double t = static_cast<double>(sequence) / room.pvRateHz();
    const sim::Truth truth = room.truth(t);
    const sensors::ColorFrame pv = room.renderPv(sequence);
    const sensors::PinholeIntrinsics& k = pv.intrinsics;
    const Rigid3 true_pv_from_world = (truth.world_from_holo * truth_rig.holo_from_pv).inverse();
    const Rigid3 cam_from_marker1 =
        on_file.cam_from_cam_rgb * detect(room.renderColor(static_cast<std::uint64_t>(t * room.colorRateHz())), s.marker1.definition);
    const Rigid3 holo_from_femur = holoFromTargetViaMarker1(on_file.holo_from_pv * detect(pv, s.marker1.definition), cam_from_marker1,
                                                            between(truth.world_from_cam, truth.world_from_femur));
    const Rigid3 holo_from_drill = holoFromDrill(on_file.holo_from_pv * detect(pv, s.drill.cube), s.drill.drill_from_cube.inverse());
    struct Point {
      const char* name;
      Eigen::Vector3d world, holo;
    };
    for (const Point& p : {Point{"entry", truth.world_from_femur * plan.entry_mm, holo_from_femur * plan.entry_mm},
                           Point{"drill tip", truth.world_from_drill.translation(), holo_from_drill.translation()}}) {
      const Eigen::Vector2d seen = pixelOf(k, true_pv_from_world, p.world);
      const Eigen::Vector2d drawn = pixelOf(k, on_file.holo_from_pv.inverse(), p.holo);
      const double distance_mm = (true_pv_from_world * p.world).z();
      const double across_mm = (drawn - seen).norm() * distance_mm / k.fx;
      std::printf("t %.1f s, %s: %.2f px (%.3f mm across the line of sight at %.0f mm)\n", t, p.name, (drawn - seen).norm(),
                  across_mm, distance_mm);
      EXPECT_LT(across_mm, 1.0) << p.name << " at " << t << " s";
    }
  }
}

// (3): the robot moves the camera while the femur stays: the anchored femur does not move.
TEST(FrameChain, TheSpatialAnchorHoldsTheFemurWhileTheCameraMoves) {
  sim::Scenario s = scenario();
  s.motion.kind = sim::MotionSpec::Kind::static_pose;
  sim::OperatingRoom room(s);
  const sim::Truth truth = room.truth(0);
  const SpatialAnchor anchor{between(truth.world_from_cam, truth.world_from_anchor),
                             between(truth.world_from_base, truth.world_from_cam)};
  const Rigid3 anchor_from_femur = between(truth.world_from_anchor, truth.world_from_femur);
  for (int step = 0; step < 5; ++step) {
    // The camera swings up to 20 degrees about the femoral head and 80 mm sideways.
    const Rigid3 world_from_cam = Rigid3::translation({16.0 * step, -10.0 * step, 5.0 * step}) *
                                  truth.world_from_cam * Rigid3::fromAxisAngle(Eigen::Vector3d(0.02, -0.07, 0.01) * step);
    const Rigid3 tracked =
        anchorFromTarget(anchor, between(truth.world_from_base, world_from_cam), between(world_from_cam, truth.world_from_femur));
    EXPECT_THAT(tracked, PoseNear(anchor_from_femur, 1e-9, 1e-6)) << step;
  }
}

// A frame graph holding the same edges resolves the same chain.
TEST(FrameChain, TheFrameGraphResolvesTheSameChain) {
  const sim::Scenario s = scenario();
  sim::OperatingRoom room(s);
  const sim::Truth truth = room.truth(9.0);
  const Rigid3 holo_from_marker1 = between(truth.world_from_holo, truth.world_from_marker1);
  const Rigid3 cam_from_marker1 = between(truth.world_from_cam, truth.world_from_marker1);
  const Rigid3 cam_from_femur = between(truth.world_from_cam, truth.world_from_femur);
  geometry::FrameGraph graph;
  const TimePoint now{};
  graph.setTransform("holo", "marker1", holo_from_marker1, now);
  graph.setTransform("cam", "marker1", cam_from_marker1, now);
  graph.setTransform("cam", "femur", cam_from_femur, now);
  graph.setTransform("holo", "cube", between(truth.world_from_holo, truth.world_from_cube), now);
  graph.setStaticTransform("cube", "drill", s.drill.drill_from_cube.inverse());
  const geometry::FrameLookup femur = graph.resolve("holo", "femur");
  ASSERT_TRUE(femur.ok()) << femur.message;
  EXPECT_THAT(femur.dst_from_src, PoseNear(holoFromTargetViaMarker1(holo_from_marker1, cam_from_marker1, cam_from_femur), 1e-12, 1e-9));
  const geometry::FrameLookup drill = graph.resolve("femur", "drill");
  ASSERT_TRUE(drill.ok()) << drill.message;
  EXPECT_THAT(drill.dst_from_src, PoseNear(between(truth.world_from_femur, truth.world_from_drill), 1e-9, 1e-9));
}

// With marker poses detected in the rendered headset (pv) and camera (cam_rgb) frames.
TEST(FrameChain, EquationsWithDetectedMarkersStayWithinTheTrackersAccuracy) {
  const sim::Scenario s = scenario();
  sim::OperatingRoom room(s);
  const sim::RigCalibration& calibration = room.trueCalibration();
  MarkerDetector detect;
  // (4) during the glance at marker2 (t = 0.5 s).
  {
    const std::uint64_t sequence = 15;
    const double t = static_cast<double>(sequence) / room.pvRateHz();
    const sim::Truth truth = room.truth(t);
    const Rigid3 holo_from_marker2 = calibration.holo_from_pv * detect(room.renderPv(sequence), s.marker2.definition);
    const auto robot = room.renderRobot(static_cast<std::uint64_t>(t * room.robotRateHz()));
    const Rigid3 cam_from_holo = camFromHoloViaMarker2((robot.base_from_ee * s.robot.ee_from_cam).inverse(),
                                                       calibration.base_from_marker2, holo_from_marker2);
    // marker2 is about a metre from the headset: a 60 mm tag gives its depth to a few mm.
    EXPECT_THAT(cam_from_holo, PoseNear(between(truth.world_from_cam, truth.world_from_holo), 1.0 * kDeg, 10.0));
  }
  // (1) and (5) once the headset looks at the site (t = 9 s, the drill near the entry).
  {
    const std::uint64_t sequence = 270;
    const double t = static_cast<double>(sequence) / room.pvRateHz();
    const sim::Truth truth = room.truth(t);
    const sensors::ColorFrame pv = room.renderPv(sequence);
    const Rigid3 holo_from_marker1 = calibration.holo_from_pv * detect(pv, s.marker1.definition);
    const Rigid3 cam_from_marker1 =
        calibration.cam_from_cam_rgb * detect(room.renderColor(static_cast<std::uint64_t>(t * room.colorRateHz())), s.marker1.definition);
    const Rigid3 holo_from_femur = holoFromTargetViaMarker1(holo_from_marker1, cam_from_marker1,
                                                            between(truth.world_from_cam, truth.world_from_femur));
    EXPECT_THAT(holo_from_femur, PoseNear(between(truth.world_from_holo, truth.world_from_femur), 1.0 * kDeg, 5.0));
    const Rigid3 holo_from_drill = holoFromDrill(calibration.holo_from_pv * detect(pv, s.drill.cube), s.drill.drill_from_cube.inverse());
    EXPECT_THAT(holo_from_drill, PoseNear(between(truth.world_from_holo, truth.world_from_drill), 1.0 * kDeg, 5.0));
  }
}

}  // namespace
}  // namespace hipnav::guidance
