// FrameGraph: resolution along paths, missing and stale edges.
#include "geometry/frame_graph.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "base/error.h"
#include "support/pose_matchers.h"

namespace hipnav::geometry {
namespace {

using hipnav::testing::PoseNear;
using hipnav::testing::randomPose;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using namespace std::chrono_literals;

TEST(FrameGraph, ResolvesAChainInBothDirections) {
  std::mt19937_64 rng(11);
  for (int i = 0; i < 200; ++i) {
    const Rigid3 holo_from_tof = randomPose(rng), tof_from_target = randomPose(rng), target_from_femur = randomPose(rng);
    FrameGraph graph;
    const TimePoint t{};
    graph.setTransform("holo", "tof", holo_from_tof, t);
    graph.setTransform("ir_target", "tof", tof_from_target.inverse(), t);  // stored the other way round
    graph.setStaticTransform("ir_target", "femur", target_from_femur);

    const FrameLookup lookup = graph.resolve("holo", "femur");
    ASSERT_TRUE(lookup.ok()) << lookup.message;
    EXPECT_THAT(lookup.dst_from_src, PoseNear(holo_from_tof * tof_from_target * target_from_femur, 1e-12, 1e-9));
    EXPECT_THAT(lookup.path, ElementsAre("holo", "tof", "ir_target", "femur"));
    const FrameLookup back = graph.resolve("femur", "holo");
    ASSERT_TRUE(back.ok());
    EXPECT_THAT(back.dst_from_src, PoseNear(lookup.dst_from_src.inverse(), 1e-12, 1e-9));
  }
}

TEST(FrameGraph, SameFrameIsIdentity) {
  FrameGraph graph;
  graph.setTransform("a", "b", Rigid3::translation({1, 2, 3}), TimePoint{});
  const FrameLookup lookup = graph.resolve("a", "a");
  ASSERT_TRUE(lookup.ok());
  EXPECT_THAT(lookup.dst_from_src, PoseNear(Rigid3(), 0, 0));
}

TEST(FrameGraph, ReplacingAnEdgeInEitherDirectionKeepsOneEdge) {
  FrameGraph graph;
  graph.setTransform("a", "b", Rigid3::translation({1, 0, 0}), TimePoint{});
  graph.setTransform("b", "a", Rigid3::translation({0, 5, 0}), TimePoint{});
  const FrameLookup lookup = graph.resolve("a", "b");
  ASSERT_TRUE(lookup.ok());
  EXPECT_THAT(lookup.dst_from_src, PoseNear(Rigid3::translation({0, -5, 0}), 1e-12, 1e-12));
}

TEST(FrameGraph, UnknownFrameNamesTheFrame) {
  FrameGraph graph;
  graph.setTransform("holo", "tof", Rigid3(), TimePoint{});
  const FrameLookup lookup = graph.resolve("holo", "drill");
  EXPECT_EQ(lookup.status, FrameStatus::unknown_frame);
  EXPECT_THAT(lookup.message, HasSubstr("'drill'"));
}

TEST(FrameGraph, NoPathSaysWhatEachSideReaches) {
  FrameGraph graph;
  graph.setTransform("holo", "tof", Rigid3(), TimePoint{});
  graph.setTransform("cam", "femur", Rigid3(), TimePoint{});
  const FrameLookup lookup = graph.resolve("holo", "femur");
  EXPECT_EQ(lookup.status, FrameStatus::no_path);
  EXPECT_THAT(lookup.message, HasSubstr("'holo' reaches {holo, tof}"));
  EXPECT_THAT(lookup.message, HasSubstr("'femur' reaches {cam, femur}"));
}

TEST(FrameGraph, StaleEdgeIsNamedWithItsAge) {
  FrameGraph graph;
  const TimePoint now = TimePoint{} + 10s;
  graph.setTransform("holo", "tof", Rigid3(), now - 10ms);
  graph.setTransform("tof", "ir_target", Rigid3(), now - 250ms);
  graph.setStaticTransform("ir_target", "femur", Rigid3());  // calibrations never go stale
  const FrameLookup lookup = graph.resolve("holo", "femur", now, 100ms);
  EXPECT_EQ(lookup.status, FrameStatus::stale);
  EXPECT_THAT(lookup.message, HasSubstr("tof_from_ir_target is 250 ms old"));
  EXPECT_THAT(lookup.message, HasSubstr("limit 100 ms"));
  EXPECT_THAT(lookup.message, ::testing::Not(HasSubstr("holo_from_tof")));
  ASSERT_TRUE(lookup.oldest.has_value());
  EXPECT_EQ(*lookup.oldest, now - 250ms);

  EXPECT_TRUE(graph.resolve("holo", "femur", now, 300ms).ok());
  EXPECT_TRUE(graph.resolve("holo", "femur").ok());  // no age limit
}

TEST(FrameGraph, PrefersAFreshPathOverAShorterStaleOne) {
  FrameGraph graph;
  const TimePoint now = TimePoint{} + 1s;
  const Rigid3 direct = Rigid3::translation({1, 0, 0});
  const Rigid3 via_cam = Rigid3::translation({2, 0, 0});
  graph.setTransform("holo", "femur", direct, now - 500ms);
  graph.setTransform("holo", "cam", via_cam, now - 5ms);
  graph.setTransform("cam", "femur", Rigid3(), now - 5ms);
  const FrameLookup lookup = graph.resolve("holo", "femur", now, 100ms);
  ASSERT_TRUE(lookup.ok()) << lookup.message;
  EXPECT_THAT(lookup.path, ElementsAre("holo", "cam", "femur"));
  EXPECT_THAT(lookup.dst_from_src, PoseNear(via_cam, 0, 1e-12));
  // Without an age limit the shortest path wins.
  EXPECT_THAT(graph.resolve("holo", "femur").path, ElementsAre("holo", "femur"));
}

TEST(FrameGraph, RemovingAnEdgeBreaksThePath) {
  FrameGraph graph;
  graph.setTransform("a", "b", Rigid3(), TimePoint{});
  graph.setTransform("b", "c", Rigid3(), TimePoint{});
  EXPECT_TRUE(graph.removeTransform("c", "b"));
  EXPECT_FALSE(graph.removeTransform("c", "b"));
  EXPECT_EQ(graph.resolve("a", "c").status, FrameStatus::unknown_frame);
  EXPECT_FALSE(graph.hasFrame("c"));
  EXPECT_THAT(graph.frames(), ElementsAre("a", "b"));
}

TEST(FrameGraph, RejectsEmptyAndSelfEdges) {
  FrameGraph graph;
  EXPECT_THROW(graph.setTransform("", "b", Rigid3(), TimePoint{}), InvalidInput);
  EXPECT_THROW(graph.setTransform("a", "a", Rigid3(), TimePoint{}), InvalidInput);
}

}  // namespace
}  // namespace hipnav::geometry

namespace hipnav::geometry {
namespace {

// An edge stamped in the future by more than the age limit comes from a wrong clock: not fresh.
TEST(FrameGraph, AnEdgeFromTheFutureIsNotFresh) {
  FrameGraph g;
  const TimePoint now{};
  g.setTransform("a", "b", Rigid3(), now + fromMilliseconds(50));
  EXPECT_TRUE(g.resolve("a", "b", now, fromMilliseconds(100)).ok());
  g.setTransform("a", "b", Rigid3(), now + fromMilliseconds(150));
  EXPECT_EQ(g.resolve("a", "b", now, fromMilliseconds(100)).status, FrameStatus::stale);
}

// A drill turning 1 deg and moving 2 mm between two frames 20 ms apart (50 deg/s, 100 mm/s): resolved 10 ms after
// its last pose, its covariance grows by the motion in between, 1 sigma per axis (0.5 deg and 1 mm); at the pose's
// own time it is the measured one. The edge stored the other way round turns the same (its speed is the other
// origin's).
TEST(FrameGraph, AMovingEdgeResolvedAtAnotherTimeCarriesItsMotion) {
  const PoseCovariance measured = isotropicCovariance(0.1, 0.2);
  const double turn_rad = 1.0 * M_PI / 180;
  const Rigid3 before(Eigen::Quaterniond::Identity(), Eigen::Vector3d(10, 0, 0));
  const Rigid3 after(Eigen::Quaterniond(Eigen::AngleAxisd(turn_rad, Eigen::Vector3d::UnitZ())), Eigen::Vector3d(10, 2, 0));
  const TimePoint t0{}, t1 = t0 + 20ms;
  for (const bool reversed : {false, true}) {
    FrameGraph graph;
    for (const auto& [pose, stamp] : {std::pair{before, t0}, std::pair{after, t1}}) {
      if (reversed)
        graph.setTransform("drill", "anchor", pose.inverse(), stamp, inverseCovariance(pose, measured));
      else
        graph.setTransform("anchor", "drill", pose, stamp, measured);
    }
    const FrameLookup at_pose = graph.resolve("anchor", "drill", t1, 100ms);
    ASSERT_TRUE(at_pose.ok() && at_pose.covariance);
    EXPECT_LT((*at_pose.covariance - measured).norm(), 1e-9 * measured.norm());
    const FrameLookup later = graph.resolve("anchor", "drill", t1 + 10ms, 100ms);
    ASSERT_TRUE(later.ok() && later.covariance);
    const double rotation_sigma = 0.5 * M_PI / 180, motion_mm = 1.0;
    for (int axis = 0; axis < 3; ++axis) {
      EXPECT_NEAR((*later.covariance)(axis, axis) - measured(axis, axis), rotation_sigma * rotation_sigma, 1e-9) << reversed;
      if (!reversed)
        EXPECT_NEAR((*later.covariance)(3 + axis, 3 + axis) - measured(3 + axis, 3 + axis), motion_mm * motion_mm, 1e-6);
    }
    // Before the pose (a frame older than the drill's last pose) the same motion applies.
    const FrameLookup earlier = graph.resolve("anchor", "drill", t1 - 10ms, 100ms);
    ASSERT_TRUE(earlier.covariance);
    EXPECT_NEAR((*earlier.covariance)(0, 0), (*later.covariance)(0, 0), 1e-12);
  }
}

// The first pose after a gap has no rate: resolved at its own time its covariance is the measured one, at another
// time unknown (so the guidance shows it as not tracked rather than guess); static edges never move.
TEST(FrameGraph, AFirstPoseResolvedAtAnotherTimeHasAnUnknownError) {
  const PoseCovariance measured = isotropicCovariance(0.1, 0.2);
  const TimePoint t0{};
  FrameGraph graph;
  graph.setStaticTransform("drill", "tip", Rigid3(), measured);
  graph.setTransform("anchor", "drill", Rigid3(), t0 - 1s, measured);
  graph.removeTransform("anchor", "drill");  // lost ...
  graph.setTransform("anchor", "drill", Rigid3(), t0, measured);  // ... and seen again 1 s later
  EXPECT_TRUE(graph.resolve("anchor", "tip", t0, 100ms).covariance.has_value());
  const FrameLookup later = graph.resolve("anchor", "tip", t0 + 5ms, 100ms);
  ASSERT_TRUE(later.ok());
  EXPECT_FALSE(later.covariance.has_value());
  graph.setTransform("anchor", "drill", Rigid3(), t0 + 30ms, measured);  // the second pose: still, a zero rate
  const FrameLookup still = graph.resolve("anchor", "tip", t0 + 40ms, 100ms);
  ASSERT_TRUE(still.covariance.has_value());
  EXPECT_NEAR((*still.covariance - 2 * measured).norm(), 0, 1e-9);
}

}  // namespace
}  // namespace hipnav::geometry
