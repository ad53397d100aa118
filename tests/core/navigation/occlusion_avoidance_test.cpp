// The seed's 'Author + Obstacle' run, live: the workstation tracks the femur from the robot-held camera, a hand
// enters the cone, the workstation's obstacle report makes the arm move the camera to a free view, and tracking
// resumes; the guidance is never green while the femur is not tracked.
#include <gtest/gtest.h>

#include <chrono>
#include <future>

#include "navigation/calibration.h"
#include "plan/plan.h"
#include "setup/live_setup.h"
#include "sim/operating_room.h"
#include "sim/scenario.h"
#include "sim/sim_source.h"
#include "support/temp_dir.h"

namespace hipnav::navigation {
namespace {

using hipnav::testing::sourceDir;

// What the test reads from each of the session's states, in simulated time.
struct ObstacleRun {
  ObstacleRun(const plan::Plan& p, const sim::SimSource& s) : plan(p), sim(s) {}
  const plan::Plan& plan;
  const sim::SimSource& sim;
  std::optional<double> blocked_at, free_at, resumed_at;
  bool was_lost_after_block = false;
  int green_while_not_ok = 0, snapshots = 0;
  std::vector<double> entry_error_after_mm, registration_error_after_mm;
  std::shared_ptr<const CameraFemurView> last_view;
  Eigen::Vector3d camera_before = Eigen::Vector3d::Zero();
  double camera_path_to_free_mm = 0;  // how far the arm carried the camera until the view was free

  // False once the run has seen enough.
  bool observe(const SessionSnapshot& s) {
    if (s.frames == 0) return true;
    const double t = s.session_s;  // the newest frame's simulated time
    if (t > 15.5) return false;
    const sim::Truth truth = sim.truth(t);
    if (snapshots++ > 0 && !free_at) camera_path_to_free_mm += (truth.world_from_cam.translation() - camera_before).norm();
    camera_before = truth.world_from_cam.translation();
    bool femur_ok = false;
    for (const SourceStatus& src : s.update.sources)
      if (src.name == "femur") femur_ok = src.status == "ok";
    if (!femur_ok && (s.update.guidance.head == guidance::Indicator::green || s.update.guidance.shaft == guidance::Indicator::green))
      ++green_while_not_ok;
    if (!blocked_at && truth.cone_blocked && s.update.navigating) blocked_at = t;
    if (blocked_at && !free_at && !truth.cone_blocked) free_at = t;
    if (blocked_at && !femur_ok) was_lost_after_block = true;
    if (blocked_at && free_at && femur_ok && !resumed_at) resumed_at = t;
    // After recovery: the registration in the camera frame (the registration issue's bound) at the frame's own
    // instant, and the femur in the anchor (which adds the marker1 link's error and the hand-eye calibration's).
    if (resumed_at && t > *resumed_at + 0.5 && s.camera_view && s.camera_view->result.pose_valid && s.camera_view != last_view) {
      last_view = s.camera_view;
      const sim::Truth at_frame = sim.truth(static_cast<double>(s.camera_view->device_time_ns) * 1e-9);
      const geometry::Rigid3 cam_from_femur = at_frame.world_from_cam.inverse() * at_frame.world_from_femur;
      registration_error_after_mm.push_back(
          (s.camera_view->result.cam_from_femur * plan.entry_mm - cam_from_femur * plan.entry_mm).norm());
      if (s.anchor_from_femur) {
        const geometry::Rigid3 truth_anchor_from_femur = truth.world_from_anchor.inverse() * truth.world_from_femur;
        entry_error_after_mm.push_back((*s.anchor_from_femur * plan.entry_mm - truth_anchor_from_femur * plan.entry_mm).norm());
      }
    }
    return true;
  }
};

TEST(OcclusionAvoidance, TheArmMovesTheCameraToAFreeViewAndTrackingResumes) {
  const plan::LoadedPlan loaded = plan::loadPlan(sourceDir() / "plans/demo.plan.json");
  setup::SessionRequest request;
  request.source = (sourceDir() / "resources/scenarios/navigate-depth-obstacle.json").string();
  // Lockstep: the simulated world waits for the workstation, so the arm's response is measured in simulated time
  // whatever the machine's load (a live run under load once took 4.4 s of simulated time for the free view).
  request.lockstep = true;
  // The drill calibrated from the truth (its calibration is tested elsewhere; this scenario's drill is not pivoted).
  hipnav::testing::TempDir drill_dir_;
  {
    const sim::Scenario scenario = sim::loadScenario(request.source, sourceDir() / "resources").scenario;
    const sim::Truth t = sim::OperatingRoom(scenario).truth(10);
    navigation::DrillCalibration c{"cube", t.world_from_cube.inverse() * t.world_from_drill};
    c.marker_geometry = navigation::markerGeometry(scenario.drill.cube);
    c.recording = "the simulator's truth";
    request.drill_calibration = drill_dir_ / "drill.json";
    navigation::saveDrillCalibration(c, request.drill_calibration);
  }
  setup::OpenedSession opened = setup::openSession(request, loaded.plan);
  ASSERT_EQ(opened.femur_source, guidance::FemurSource::depth_camera);
  LiveSession& session = *opened.session;
  auto* sim = dynamic_cast<sim::SimSource*>(&session.source());
  ASSERT_NE(sim, nullptr);
  ObstacleRun run(loaded.plan, *sim);
  std::promise<void> seen_enough;
  bool watching = true;  // on the worker thread only
  session.setRefreshHook([&](const SessionSnapshot& s) {
    if (!watching) return;
    watching = run.observe(s) && s.source_state == sensors::SourceState::running;  // or the simulator ended early
    if (!watching) seen_enough.set_value();
  });
  session.start();
  // A bound on a stalled run only, far beyond the 15.5 s of simulated time in slow motion.
  const bool in_time = seen_enough.get_future().wait_for(std::chrono::minutes(10)) == std::future_status::ready;
  session.stop();
  for (const LogLine& line : session.takeLog())
    if (line.text.rfind("robot:", 0) != 0 || line.text.find("free view") == std::string::npos) std::cout << line.session_s << " s " << line.text << '\n';
  ASSERT_TRUE(in_time) << "the session did not reach 15.5 s of simulated time in 10 minutes";
  ASSERT_EQ(session.source().failureMessage(), "");
  const std::optional<double>&blocked_at = run.blocked_at, &free_at = run.free_at, &resumed_at = run.resumed_at;
  ASSERT_TRUE(blocked_at.has_value()) << "the hand never entered the cone while navigating";
  ASSERT_TRUE(free_at.has_value()) << "the view never came free";
  std::cout << "cone blocked at " << *blocked_at << " s, free at " << *free_at << " s, tracking "
            << (resumed_at ? "resumed at " + std::to_string(*resumed_at) + " s" : std::string("never resumed"))
            << (run.was_lost_after_block ? " (lost in between)" : " (never lost)") << "; camera moved "
            << run.camera_path_to_free_mm << " mm until then\n";
  // The target, on the simulated clock.
  EXPECT_LT(*free_at - *blocked_at, 2.0) << "a free view within 2 s of the hand entering the cone";
  EXPECT_GT(run.camera_path_to_free_mm, 30.0) << "the arm moved the camera";
  ASSERT_TRUE(resumed_at.has_value()) << "tracking never resumed";
  EXPECT_EQ(run.green_while_not_ok, 0) << "green while the femur was not tracked";
  std::vector<double>& registration_error_after_mm = run.registration_error_after_mm;
  std::vector<double>& entry_error_after_mm = run.entry_error_after_mm;
  ASSERT_GT(registration_error_after_mm.size(), 20u);
  double mean = 0;
  for (double e : registration_error_after_mm) mean += e / static_cast<double>(registration_error_after_mm.size());
  std::sort(entry_error_after_mm.begin(), entry_error_after_mm.end());
  std::cout << "after recovery, from the moved camera: registration error at the entry " << mean << " mm mean over "
            << registration_error_after_mm.size() << " frames; the anchored femur "
            << (entry_error_after_mm.empty() ? 0.0 : entry_error_after_mm[entry_error_after_mm.size() / 2]) << " mm median, "
            << (entry_error_after_mm.empty() ? 0.0 : entry_error_after_mm.back()) << " mm worst\n";
  EXPECT_LT(mean, 0.5) << "the registration issue's bound";
  // The femur in the anchor from the moved camera: the registration, the arm's reported pose, the hand-eye
  // calibration on file and the marker1 link, against the truth; a wrong link in that chain is off by far more.
  ASSERT_GT(entry_error_after_mm.size(), 20u);
  EXPECT_LT(entry_error_after_mm[entry_error_after_mm.size() / 2], 1.5) << "the depth path's target at the entry";
  EXPECT_LT(entry_error_after_mm.back(), 3.0);
}

// The control experiment: the same hand in front of a still camera blocks the view for longer than the 2 s the
// arm is given, so a view free within 2 s is the arm's doing.
TEST(OcclusionAvoidance, TheHandAloneBlocksAStillCameraForLongerThanTwoSeconds) {
  sim::Scenario s = sim::loadScenario(sourceDir() / "resources/scenarios/navigate-depth-obstacle.json", sourceDir() / "resources").scenario;
  s.robot.workstation_control = false;  // the arm holds the camera where it starts
  sim::OperatingRoom room(s);
  double blocked_s = 0;
  for (double t = 0; t < s.duration_s; t += 0.01)
    if (room.truth(t).cone_blocked) blocked_s += 0.01;
  std::cout << "still camera: the cone is blocked for " << blocked_s << " s\n";
  EXPECT_GT(blocked_s, 2.0);
}

}  // namespace
}  // namespace hipnav::navigation
