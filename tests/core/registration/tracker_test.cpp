// Markerless registration on simulated depth of the real femur (640x480, 700 mm, the default noise): global
// registration from random orientations (femur on or above the table) and its time budget, tracking a moving femur within the bounds, loss detected and
// recovered by itself, obstacles in the cone reported, the descriptor cache.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdlib>
#include <random>
#include <string_view>

#include "base/error.h"
#include "base/log.h"
#include "registration/femur_tracker.h"
#include "registration/global_registration.h"
#include "random_poses.h"
#include "registration_fixture.h"

namespace hipnav::registration {
namespace {

using testing::camFromFemur;
using testing::DemoFemur;
using testing::demoFemur;
using testing::depthScenario;
constexpr double kDeg = 3.14159265358979323846 / 180;

const RoiSphere kRoi{{0, 0, 700}, testing::kRoiRadiusMm};

double treAtEntry(const geometry::Rigid3& estimate, const geometry::Rigid3& truth) {
  const Eigen::Vector3d entry = demoFemur().plan.plan.entry_mm;
  return (estimate * entry - truth * entry).norm();
}

// `count` femur poses turned about the head, on or above the table (random_poses.h).
sim::Scenario randomPoses(int count, std::uint64_t seed, double max_turn_deg = 180) {
  return testing::randomPoses(depthScenario(), count, seed, max_turn_deg).scenario;
}

// 100 poses each, no initial guess, the femur on or above the table (random_poses.h). Within 45 deg of the working
// view (the femur lies on the table, the camera was placed by hand to see the head and neck) and in uniformly random
// orientations: the 95 %. Among the latter are views of little more than the head (a sphere: any turn about
// its centre fits) and views where the shaft, pointing at the camera, hides most of the head; those must be refused,
// never accepted wrongly. Timing: tests/benchmarks/registration_bench (printed here too, not asserted: sanitizer
// builds are slower).
struct GlobalCase {
  double max_turn_deg;
  int min_found;
};
// The search's time budget on this thread's CPU time: what these tests find must not depend on how loaded the
// machine is (the wall-clock budget is OutOfTimeRefusesInsteadOfGuessing's, and the benchmarks').
GlobalOptions loadIndependent() {
  GlobalOptions o;
  o.budget_on_thread_cpu = true;
  return o;
}
TrackerOptions loadIndependentTracker() {
  TrackerOptions o;
  o.global = loadIndependent();
  return o;
}

class GlobalRegistrationFrom : public ::testing::TestWithParam<GlobalCase> {};

TEST_P(GlobalRegistrationFrom, RandomPosesFindsTheFemurAndNeverAcceptsAWrongPose) {
  const testing::RandomPoses poses = testing::randomPoses(depthScenario(), 100, 11, GetParam().max_turn_deg);
  sim::OperatingRoom room(poses.scenario);
  int found = 0, wrong_accepted = 0;
  double time_sum = 0, time_max = 0;
  for (std::uint64_t k = 1; k <= 100; ++k) {
    const geometry::Rigid3 truth = camFromFemur(room.truth(double(k)));
    const GlobalResult g = registerGlobally(cropToRoi(room.renderDepth(k), kRoi, 2), *demoFemur().model, loadIndependent());
    const double tre = treAtEntry(g.cam_from_femur, truth);
    if (g.success && tre < 2.0) ++found;
    if (g.success && tre >= 2.0) ++wrong_accepted;
    if (!g.success || tre >= 2.0)
      std::cout << "pose " << k << (g.success ? ": WRONG, TRE " : ": refused, TRE ") << tre << " mm, " << g.scene_points << " scene points, "
                << g.attempts << " rounds: " << g.reason << '\n';
    time_sum += g.time_ms;
    time_max = std::max(time_max, g.time_ms);
  }
  std::cout << "global registration within " << GetParam().max_turn_deg << " deg: " << found << "/100 found, " << wrong_accepted
            << " wrong accepted; " << time_sum / 100 << " ms mean, " << time_max << " ms slowest; " << poses.rejected_through_table
            << " draws through the table drawn again\n";
  EXPECT_GE(found, GetParam().min_found);
  EXPECT_EQ(wrong_accepted, 0);  // a wrong pose must fail the success test, not be tracked
}

INSTANTIATE_TEST_SUITE_P(Turns, GlobalRegistrationFrom, ::testing::Values(GlobalCase{45, 98}, GlobalCase{180, 95}),
                         [](const auto& test) { return "within" + std::to_string(int(test.param.max_turn_deg)) + "deg"; });

// The time budget bounds the search: out of time is a refusal with its reason, never an untested pose.
TEST(GlobalRegistration, OutOfTimeRefusesInsteadOfGuessing) {
  sim::OperatingRoom room(depthScenario());
  const auto points = cropToRoi(room.renderDepth(0), kRoi, 2);
  GlobalOptions o;
  EXPECT_TRUE(registerGlobally(points, *demoFemur().model, o).success);
  o.time_budget_ms = 1;
  const GlobalResult g = registerGlobally(points, *demoFemur().model, o);
  EXPECT_FALSE(g.success);
  EXPECT_FALSE(g.reason.empty());
  o.time_budget_ms = 0;
  EXPECT_THROW(registerGlobally(points, *demoFemur().model, o), InvalidInput);
}

// The range: the camera 500 to 900 mm from the femoral head, the default noise (it grows with z^2).
class FemurTrackerAt : public ::testing::TestWithParam<double> {};

TEST_P(FemurTrackerAt, TracksAMovingFemurWithinHalfAMillimetreAndHalfADegree) {
  sim::Scenario s = depthScenario();  // gentle sway of 5 mm and up to 0.6 deg of roll
  s.duration_s = 6;
  s.depth_camera.distance_mm = GetParam();
  sim::OperatingRoom room(s);
  FemurTracker tracker(demoFemur().model, RoiSphere{{0, 0, GetParam()}, testing::kRoiRadiusMm}, loadIndependentTracker());
  double tre_sum = 0, rot_sum = 0, tre_max = 0;
  int valid = 0;
  const int frames = 180;
  for (int k = 0; k < frames; ++k) {
    const sensors::DepthFrame frame = room.renderDepth(static_cast<std::uint64_t>(k));
    const TrackingResult r = tracker.update(frame);
    if (!r.pose_valid) continue;
    const geometry::Rigid3 truth = camFromFemur(room.truth(double(k) / s.depth_camera.rate_hz));
    const double tre = treAtEntry(r.cam_from_femur, truth);
    tre_sum += tre;
    tre_max = std::max(tre_max, tre);
    rot_sum += (truth.inverse() * r.cam_from_femur).rotationAngle() / kDeg;
    ++valid;
    EXPECT_EQ(r.state, TrackingState::tracking);
    ASSERT_TRUE(r.obstacles);
    EXPECT_FALSE(r.obstacles->blocked()) << k;
    EXPECT_LT(r.obstacles->occluded_fraction, 0.05) << k;
  }
  EXPECT_GE(valid, frames - 1);  // the first frame may need a second global attempt
  EXPECT_LE(tre_sum / valid, 0.5);
  EXPECT_LE(rot_sum / valid, 0.5);
  EXPECT_LT(tre_max, 1.0);
  std::cout << GetParam() << " mm: TRE at entry " << tre_sum / valid << " mm mean, " << tre_max << " max; rotation "
            << rot_sum / valid << " deg mean\n";
}

INSTANTIATE_TEST_SUITE_P(Distances, FemurTrackerAt, ::testing::Values(500.0, 700.0, 900.0),
                         [](const auto& test) { return std::to_string(int(test.param)) + "mm"; });

TEST(FemurTracker, DetectsLossAndRecoversByItself) {
  sim::Scenario s = depthScenario();
  sim::OperatingRoom room(s);
  FemurTracker tracker(demoFemur().model, kRoi, loadIndependentTracker());
  ASSERT_TRUE(tracker.update(room.renderDepth(0)).pose_valid);
  ASSERT_TRUE(tracker.update(room.renderDepth(1)).pose_valid);
  // A frame from another pose: the femur turned 40 deg about its head. The warm start cannot explain it.
  sim::OperatingRoom turned(randomPoses(1, 5));
  const TrackingResult jump = tracker.update(turned.renderDepth(1));
  EXPECT_FALSE(jump.pose_valid);
  EXPECT_EQ(jump.state, TrackingState::lost);
  EXPECT_FALSE(jump.reason.empty());
  // A malformed frame: not a crash, not a pose.
  sensors::DepthFrame bad = room.renderDepth(2);
  bad.depth_mm.data.resize(10);
  bad.depth_mm.width = 5;
  const TrackingResult broken = tracker.update(bad);
  EXPECT_FALSE(broken.pose_valid);
  EXPECT_NE(broken.reason.find("bad frame"), std::string::npos) << broken.reason;
  // Then good frames again: global registration by itself, and tracking.
  const TrackingResult again = tracker.update(room.renderDepth(3));
  EXPECT_TRUE(again.global_run);
  EXPECT_TRUE(again.pose_valid) << again.reason;
  EXPECT_LT(treAtEntry(again.cam_from_femur, camFromFemur(room.truth(3 / s.depth_camera.rate_hz))), 1.0);
  const TrackingResult next = tracker.update(room.renderDepth(4));
  EXPECT_FALSE(next.global_run);
  EXPECT_EQ(next.state, TrackingState::tracking) << next.reason;
}

TEST(FemurTracker, ReportsAHandInTheConeAndNeverAWrongPose) {
  sim::Scenario s = depthScenario();
  s.duration_s = 6;
  sim::OccluderSpec hand;
  hand.kind = "hand";
  hand.start_s = 1.0;
  hand.duration_s = 4.0;
  s.occluders = {hand};
  sim::OperatingRoom room(s);
  FemurTracker tracker(demoFemur().model, kRoi, loadIndependentTracker());
  int blocked_frames = 0, reported = 0, false_alarms = 0, wrong = 0;
  double max_occluded = 0;
  for (std::uint64_t k = 0; k < 180; ++k) {
    const double t = double(k) / s.depth_camera.rate_hz;
    const sim::Truth truth = room.truth(t);
    const TrackingResult r = tracker.update(room.renderDepth(k));
    if (r.pose_valid && treAtEntry(r.cam_from_femur, camFromFemur(truth)) > 2.0) {
      ++wrong;
      std::cout << "wrong pose at " << t << " s: TRE " << treAtEntry(r.cam_from_femur, camFromFemur(truth)) << " mm, fitness "
                << r.fitness << (r.global_run ? " (global)" : "") << ", occluded " << (r.obstacles ? r.obstacles->occluded_fraction : -1) << '\n';
    }
    if (!r.obstacles) continue;
    if (truth.cone_blocked) {
      ++blocked_frames;
      if (r.obstacles->blocked()) ++reported;
      max_occluded = std::max(max_occluded, r.obstacles->occluded_fraction);
    } else if (truth.world_from_occluder.empty() && r.obstacles->blocked()) {
      ++false_alarms;  // nothing in the room (the wider cone to the whole femur may see the hand before the truth's)
    }
  }
  EXPECT_EQ(wrong, 0);
  ASSERT_GT(blocked_frames, 5);
  EXPECT_GE(reported, blocked_frames * 9 / 10);
  EXPECT_EQ(false_alarms, 0);
  EXPECT_GT(max_occluded, 0.1);
}

TEST(FemurModel, CachesItsDescriptorsAndRecomputesADamagedCache) {
  hipnav::testing::TempDir dir;
  const DemoFemur& f = demoFemur();
  FemurModelOptions o;
  o.region = {f.anatomy.head.centre_mm, 60};
  const auto first = FemurModel::prepare(*f.plan.model, o, dir.path());
  EXPECT_FALSE(first->featuresFromCache());
  ASSERT_TRUE(std::filesystem::exists(first->cacheFile()));
  const auto second = FemurModel::prepare(*f.plan.model, o, dir.path());
  EXPECT_TRUE(second->featuresFromCache());
  EXPECT_EQ(second->featurePointCount(), first->featurePointCount());
  // Other options: another file.
  o.feature_radius_mm = 12;
  EXPECT_FALSE(FemurModel::prepare(*f.plan.model, o, dir.path())->featuresFromCache());
  o.feature_radius_mm = 15;
  // A truncated file is not trusted.
  const auto size = std::filesystem::file_size(first->cacheFile());
  std::filesystem::resize_file(first->cacheFile(), size / 2);
  const auto third = FemurModel::prepare(*f.plan.model, o, dir.path());
  EXPECT_FALSE(third->featuresFromCache());
  EXPECT_EQ(std::filesystem::file_size(first->cacheFile()), size);  // and written again whole
}

}  // namespace
}  // namespace hipnav::registration
