// The guidance computation of one frame: the frame chain resolved in the frame graph (with its age check), the
// drill's errors against the plan and the head/shaft states. Target: <= 50 us per frame.
#include <benchmark/benchmark.h>

#include "guidance/guidance.h"

namespace {

using hipnav::TimePoint;
using hipnav::geometry::FrameGraph;
using hipnav::geometry::Rigid3;

hipnav::guidance::GuidanceTarget demoTarget() {
  hipnav::plan::Plan plan;
  plan.entry_mm = {17.7, 33.1, 101.4};
  plan.direction = Eigen::Vector3d(-0.159, -0.749, -0.643).normalized();
  return hipnav::guidance::targetFromPlan(plan);
}

// The graph a navigation session holds: the anchored IR targets and image markers, their calibrations, the
// femur's registration, the headset and the robot.
FrameGraph sessionGraph(TimePoint now) {
  FrameGraph g;
  g.setTransform("anchor", "ir_target_femur", Rigid3::translation({100, -50, 600}) * Rigid3::fromAxisAngle({0.2, 0.1, 0.3}), now);
  g.setStaticTransform("ir_target_femur", "femur", Rigid3::translation({-80, 60, 10}) * Rigid3::fromAxisAngle({0.0, 0.3, 0.1}));
  g.setTransform("anchor", "ir_target_drill", Rigid3::translation({80, -10, 580}) * Rigid3::fromAxisAngle({1.0, 0.2, 0.1}), now);
  g.setStaticTransform("ir_target_drill", "drill", Rigid3::translation({230, 0, -45}) * Rigid3::fromAxisAngle({0, 1.57, 0}));
  g.setTransform("anchor", "cube", Rigid3::translation({90, 0, 560}), now);
  g.setTransform("anchor", "marker2", Rigid3::translation({-400, 300, 900}), now);
  g.setStaticTransform("cube", "cube_tip", Rigid3::translation({106, 79, -93}));
  return g;
}

void BM_GuidanceFromTheFrameGraph(benchmark::State& state) {
  const auto target = demoTarget();
  const TimePoint now{};
  const FrameGraph graph = sessionGraph(now);
  for (auto _ : state) {
    const auto s = hipnav::guidance::evaluateGuidance(target, graph, now + hipnav::fromMilliseconds(30));
    benchmark::DoNotOptimize(s);
  }
}
BENCHMARK(BM_GuidanceFromTheFrameGraph);

// The errors and states alone, from a resolved femur_from_drill.
void BM_GuidanceFromAResolvedPose(benchmark::State& state) {
  const auto target = demoTarget();
  hipnav::geometry::FrameLookup lookup;
  lookup.status = hipnav::geometry::FrameStatus::ok;
  lookup.dst_from_src = Rigid3::translation({18, 32, 100}) * Rigid3::fromAxisAngle({0.1, 2.0, 0.3});
  for (auto _ : state) {
    const auto s = hipnav::guidance::evaluateGuidance(target, lookup);
    benchmark::DoNotOptimize(s);
  }
}
BENCHMARK(BM_GuidanceFromAResolvedPose);

// A stale chain: the age check finds no fresh path and names the stale edges.
void BM_GuidanceOnAStaleChain(benchmark::State& state) {
  const auto target = demoTarget();
  const TimePoint now{};
  const FrameGraph graph = sessionGraph(now);
  for (auto _ : state) {
    const auto s = hipnav::guidance::evaluateGuidance(target, graph, now + hipnav::fromMilliseconds(500));
    benchmark::DoNotOptimize(s);
  }
}
BENCHMARK(BM_GuidanceOnAStaleChain);

}  // namespace

BENCHMARK_MAIN();
