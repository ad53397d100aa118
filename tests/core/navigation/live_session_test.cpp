// The live session on the simulator: every frame reaches the navigator, the workflow is operated from another
// thread (and automatically), and a session whose frames stop turns not tracked instead of keeping its state.
#include "navigation/live_session.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <thread>

#include "base/error.h"
#include "plan/plan.h"
#include "setup/live_setup.h"
#include "sim/scenario.h"
#include "sim/sim_source.h"
#include "support/temp_dir.h"

namespace hipnav::navigation {
namespace {

using hipnav::testing::sourceDir;

struct SimSession {
  std::unique_ptr<sim::SimSource> source;
  std::unique_ptr<Navigator> navigator;
  sim::Scenario scenario;
};

// The navigate-ir scenario, shortened, rendered as fast as it goes; the drill calibrated from the truth (the
// calibration itself is tested elsewhere).
SimSession makeSession(double duration_s, bool drill_calibrated = true) {
  SimSession s;
  s.scenario = sim::loadScenario(sourceDir() / "resources/scenarios/navigate-ir.json", sourceDir() / "resources").scenario;
  s.source = std::make_unique<sim::SimSource>(s.scenario, sim::SimSourceOptions{.realtime = false, .duration_s = duration_s});
  const sim::Truth t = s.source->truth(20);
  NavigatorOptions o;
  o.ir_sensor = IrSensor::stereo;
  o.femur_target = model::loadIrTarget(sourceDir() / "resources/tools/ir_target_femur.json");
  o.drill_target = model::loadIrTarget(sourceDir() / "resources/tools/ir_target_drill.json");
  DrillCalibration calibration;
  calibration.marker = "ir_target_drill";
  calibration.marker_from_drill = t.world_from_ir_target.at("ir_target_drill").inverse() * t.world_from_drill;
  calibration.marker_geometry = markerGeometry(*o.drill_target);
  if (drill_calibrated) o.drill_calibration = calibration;
  o.touch_fiducials = s.scenario.drill.touch_fiducials;
  const RigCalibration rig = setup::navigationRig(s.source->calibration());
  s.navigator = std::make_unique<Navigator>(plan::loadPlan(sourceDir() / "plans/demo.plan.json", {.check_model = false}).plan, rig, o);
  return s;
}

void waitFinished(LiveSession& session) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(600);
  while (!session.finished() && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_TRUE(session.finished());
}

TEST(LiveSession, OperatedAutomaticallyItRegistersNavigatesAndThenTurnsNotTracked) {
  SimSession s = makeSession(26);
  sim::SimSource* source = s.source.get();
  LiveSession session(std::move(s.source), std::move(s.navigator), {.auto_operate = true, .queue_capacity = 1'000'000, .frame_clock = true});
  session.start();
  waitFinished(session);
  const SessionSnapshot end = session.snapshot();
  std::uint64_t published = 0;
  for (const sensors::StreamInfo& info : source->streams()) published += source->statistics(info.name).published;
  EXPECT_EQ(end.frames, published);
  EXPECT_EQ(end.dropped, 0u);
  EXPECT_TRUE(end.update.registration.registered) << end.update.registration.message;
  EXPECT_TRUE(end.update.navigating);
  EXPECT_NEAR(end.session_s, 26, 0.2);
  std::string log;
  for (const LogLine& l : session.takeLog()) log += l.text + "\n";
  EXPECT_NE(log.find("auto register: accepted"), std::string::npos) << log;
  EXPECT_NE(log.find("auto navigate: accepted"), std::string::npos) << log;
  EXPECT_TRUE(session.takeLog().empty());
  // The frames have stopped: once older than the plan's pose age, nothing is fresh and the arrow is grey.
  std::this_thread::sleep_for(std::chrono::milliseconds(static_cast<int>(session.maxPoseAgeMs()) + 50));
  const SessionSnapshot aged = session.snapshot();
  EXPECT_EQ(aged.update.guidance.head, guidance::Indicator::not_tracked);
  EXPECT_EQ(aged.update.guidance.shaft, guidance::Indicator::not_tracked);
  EXPECT_FALSE(aged.anchor_from_drill);
  EXPECT_FALSE(aged.femurFromDrill());
  EXPECT_GT(aged.newest_frame_age_ms, session.maxPoseAgeMs());
  // A command judges the state again: still at the clock's time, so it cannot bring the last green back.
  session.command("status", "headset");
  const SessionSnapshot after_command = session.snapshot();
  EXPECT_EQ(after_command.update.guidance.head, guidance::Indicator::not_tracked);
  EXPECT_FALSE(after_command.femurFromDrill());
}

// Without a drill calibration the automatic "register" is refused at every frame: the log says so once, not at
// every frame.
TEST(LiveSession, AnAutomaticCommandRefusedAtEveryFrameIsLoggedOnce) {
  SimSession s = makeSession(2, /*drill_calibrated=*/false);
  LiveSession session(std::move(s.source), std::move(s.navigator), {.auto_operate = true, .queue_capacity = 1'000'000, .frame_clock = true});
  session.start();
  waitFinished(session);
  int refusals = 0;
  for (const LogLine& l : session.takeLog()) refusals += l.text.rfind("auto register: refused", 0) == 0;
  EXPECT_EQ(refusals, 1);
  EXPECT_GT(session.snapshot().frames, 50u) << "a refusal at each of them";
}

double simulatedSeconds(TimePoint t) { return std::chrono::duration<double>(t.time_since_epoch()).count(); }

// What the snapshot carries against the simulator's truth at the instants of the frames behind each pose (offline,
// host time = simulated time): the drill in the femur frame (both targets seen by the same stereo pair: the
// trackers' and the drill calibration's error) and the planned entry in the anchor frame the hologram is drawn in
// (the whole IR chain: target, stereo pair, holo_from_stereo on file, the headset's pose). The factory's error of
// holo_from_stereo_left (0.1 deg over 600 mm) moves the hologram as a whole: against the truth seen through the
// published transform the chain is within the trackers' error, against the truth within that plus the factory's
// part. A chain with a wrong or inverted link is off by tens of mm.
TEST(LiveSession, WhileNavigatingTheSnapshotCarriesThePosesTheTruthHas) {
  SimSession s = makeSession(24);
  const sim::SimSource& source = *s.source;
  const plan::Plan plan = plan::loadPlan(sourceDir() / "plans/demo.plan.json", {.check_model = false}).plan;
  LiveSession session(std::move(s.source), std::move(s.navigator), {.auto_operate = true, .queue_capacity = 1'000'000, .frame_clock = true});
  int compared = 0;
  double worst_mm = 0, worst_deg = 0, sum_mm = 0, entry_sum_mm = 0, entry_worst_mm = 0;
  double tracking_sum_mm = 0, tracking_worst_mm = 0, factory_sum_mm = 0;
  const geometry::Rigid3 published_holo_from_stereo = source.calibration().holo_from_stereo_left;
  bool carried = true;
  // Every refreshed state, on the worker thread, in the frames' clock: what the test sees does not depend on load.
  session.setRefreshHook([&](const SessionSnapshot& snap) {
    if (!snap.update.navigating || !snap.update.guidance.tracked()) return;
    carried = carried && snap.femurFromDrill() && snap.anchor_from_femur && snap.pose_oldest.count("drill") &&
              snap.pose_oldest.count("femur") && snap.rates.size() >= 2;
    if (!carried) return;
    const sim::Truth at_femur = source.truth(simulatedSeconds(snap.pose_oldest.at("femur")));
    const sim::Truth at_drill = source.truth(simulatedSeconds(snap.pose_oldest.at("drill")));
    const geometry::Rigid3 truth = at_femur.world_from_femur.inverse() * at_drill.world_from_drill;
    const double drill_mm = geometry::translationDistance(*snap.femurFromDrill(), truth);
    sum_mm += drill_mm;
    worst_mm = std::max(worst_mm, drill_mm);
    worst_deg = std::max(worst_deg, geometry::rotationDistance(*snap.femurFromDrill(), truth) * 180 / M_PI);
    const Eigen::Vector3d true_entry = at_femur.world_from_anchor.inverse() * at_femur.world_from_femur * plan.entry_mm;
    const double entry_mm = (*snap.anchor_from_femur * plan.entry_mm - true_entry).norm();
    entry_sum_mm += entry_mm;
    entry_worst_mm = std::max(entry_worst_mm, entry_mm);
    const Eigen::Vector3d published_entry = at_femur.world_from_anchor.inverse() * at_femur.world_from_holo * published_holo_from_stereo *
                                            at_femur.world_from_stereo_left.inverse() * at_femur.world_from_femur * plan.entry_mm;
    const double tracking_mm = (*snap.anchor_from_femur * plan.entry_mm - published_entry).norm();
    tracking_sum_mm += tracking_mm;
    tracking_worst_mm = std::max(tracking_worst_mm, tracking_mm);
    factory_sum_mm += (published_entry - true_entry).norm();
    ++compared;
  });
  session.start();
  waitFinished(session);
  EXPECT_TRUE(carried) << "a tracked state without the drill in the femur frame, the femur in the anchor or their stamps";
  ASSERT_GT(compared, 10);
  std::printf("over %d snapshots: the drill tip in the femur frame %.3f mm mean, %.3f mm and %.3f deg worst; the entry in "
              "the anchor %.3f mm mean, %.3f mm worst (the factory's holo_from_stereo_left %.3f mm of it; against the truth "
              "through it %.3f mm mean, %.3f mm worst)\n", compared, sum_mm / compared, worst_mm, worst_deg, entry_sum_mm / compared,
              entry_worst_mm, factory_sum_mm / compared, tracking_sum_mm / compared, tracking_worst_mm);
  // The drill target's rotation error (0.2-0.3 deg) reaches the tip 234 mm away: within the guidance's 3 mm.
  EXPECT_LT(sum_mm / compared, 1.0);
  EXPECT_LT(worst_mm, 3.0);
  EXPECT_LT(worst_deg, 1.0);
  EXPECT_LT(tracking_sum_mm / compared, 1.0) << "the IR path's target at the entry, the factory's calibration taken as true";
  EXPECT_LT(tracking_worst_mm, 2.0);
  EXPECT_LT(entry_sum_mm / compared, factory_sum_mm / compared + 1.0) << "the IR path's target at the entry";
  EXPECT_LT(entry_worst_mm, factory_sum_mm / compared + 2.0);
}

// A snapshot is judged again when it is read, not only when the worker refreshed it: with a stepped clock and a
// slow refresh rate, a pose fresh at the last refresh is gone once reading time puts it past the plan's age.
TEST(LiveSession, ASnapshotReadLaterDropsPosesThatAgedSinceTheRefresh) {
  SimSession s = makeSession(3);
  std::atomic<std::int64_t> wall_ns{1'000'000'000'000};
  const auto clock = [&wall_ns] { return TimePoint(std::chrono::nanoseconds(wall_ns.load())); };
  LiveSession session(std::move(s.source), std::move(s.navigator), {.snapshot_rate_hz = 5, .queue_capacity = 1'000'000, .clock = clock});
  session.start();
  waitFinished(session);
  const SessionSnapshot fresh = session.snapshot();
  ASSERT_TRUE(fresh.anchor_from.count("ir_target_drill")) << "the drill's target is seen in the last frames";
  ASSERT_TRUE(fresh.pose_oldest.count("ir_target_drill"));
  const double age_ms = toMilliseconds(fresh.now - fresh.pose_oldest.at("ir_target_drill"));
  EXPECT_LE(age_ms, session.maxPoseAgeMs());
  // Still within the cached snapshot's life (400 ms at 5 Hz), but past the pose's: it must not be shown.
  wall_ns += static_cast<std::int64_t>((session.maxPoseAgeMs() - age_ms + 1) * 1e6);
  const SessionSnapshot aged = session.snapshot();
  EXPECT_FALSE(aged.anchor_from.count("ir_target_drill"));
  EXPECT_FALSE(aged.anchor_from_drill);
  EXPECT_FALSE(aged.update.guidance.tracked());
  EXPECT_GT(toMilliseconds(aged.now - fresh.pose_oldest.at("ir_target_drill")), session.maxPoseAgeMs());
}

TEST(LiveSession, CommandsFromAnotherThreadAreAnsweredAndLogged) {
  SimSession s = makeSession(3);
  LiveSession session(std::move(s.source), std::move(s.navigator));
  session.start();
  const guidance::CommandReply refused = session.command("navigate", "headset");
  EXPECT_FALSE(refused.accepted);
  const guidance::CommandReply accepted = session.command("register", "gui");
  EXPECT_TRUE(accepted.accepted) << accepted.message;
  waitFinished(session);
  const std::vector<LogLine> log = session.takeLog();
  ASSERT_GE(log.size(), 2u);
  EXPECT_EQ(log[0].text.rfind("headset navigate: refused", 0), 0u) << log[0].text;
  EXPECT_EQ(log[1].text.rfind("gui register: accepted", 0), 0u) << log[1].text;
  session.stop();
  session.stop();  // idempotent
}

TEST(LiveSession, RefusesMissingPartsAndBadOptions) {
  SimSession s = makeSession(1);
  EXPECT_THROW(LiveSession(nullptr, std::move(s.navigator)), InvalidInput);
  SimSession t = makeSession(1);
  EXPECT_THROW(LiveSession(std::move(t.source), std::move(t.navigator), {.snapshot_rate_hz = 0}), InvalidInput);
}

}  // namespace
}  // namespace hipnav::navigation
