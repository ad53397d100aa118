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

}  // namespace
}  // namespace hipnav::geometry
