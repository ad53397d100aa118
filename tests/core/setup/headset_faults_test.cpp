// A HoloLens 2's stream faults at the workstation, end to end: the simulator's headset served by the hl2ss emulator
// (its front VLC pair and its Unity scene), the workstation's session opened on it as `serve --source hl2ss:...`
// opens it (Hl2ssSource, navigator) and the hologram in the emulator's scene (HologramSink), driven frame by frame on
// a stepped clock: each frame sent, waited for while its stream can deliver it, the session judged, the update
// published and the scene read once the plugin has applied it. Once the guidance is green, one fault on the left
// camera: a killed stream, a 2 s stall, a truncated and a corrupted packet (each loses the stream until it is
// reopened by itself), NaN poses and unlocated ones; a short calibration before the session. Each ends in a named
// status; nothing is green on a frame older than the plan allows, the guidance and the hologram are grey 200 ms
// after the last frame, and both are green again once the stream has recovered.
#include <gtest/gtest.h>

#include <atomic>
#include <iostream>
#include <stop_token>
#include <thread>

#include <nlohmann/json.hpp>

#include "base/error.h"
#include "devices/hl2ss/emulator.h"
#include "devices/hl2ss/hologram_sink.h"
#include "devices/hl2ss/source.h"
#include "plan/plan.h"
#include "setup/emulated_headset.h"
#include "setup/live_setup.h"
#include "sim/scenario.h"
#include "sim/sim_source.h"
#include "navigation/calibration.h"
#include "geometry/rigid3.h"
#include "streaming/hologram.h"
#include "support/temp_dir.h"

namespace hipnav::setup {
namespace {

namespace hl2ss = devices::hl2ss;
using hipnav::testing::sourceDir;
using hl2ss::Port;

constexpr std::uint64_t kUtcOffsetTicks = 133'000'000'000'000'000ull;  // QPC 0 is late 2022 in FILETIME
constexpr std::int64_t kClockStartNs = 5'000'000'000;                   // the stepped clock at the simulation's t = 0
constexpr double kWaitS = 10;          // a bound on a hang, never a pace
constexpr double kFaultAtS = 25.0;     // in the drill's hold over the entry (green from about 23 s)
constexpr double kStallS = 2.0;
constexpr std::int64_t kGreyWithinNs = 200'000'000;  // a stalled or lost device is grey by then (the safety rule)
constexpr std::int64_t kMaxPoseAgeNs = 100'000'000;  // the demo plan's max pose age

enum class Fault { kill, stall, truncate, corrupt, nan_pose, unlocated };

const char* nameOf(Fault f) {
  switch (f) {
    case Fault::kill: return "kill";
    case Fault::stall: return "stall";
    case Fault::truncate: return "truncate";
    case Fault::corrupt: return "corrupt";
    case Fault::nan_pose: return "nan_pose";
    case Fault::unlocated: return "unlocated";
  }
  return "?";
}

// What the workstation showed after one stereo frame.
struct Step {
  std::int64_t t_ns = 0;  // the frame's time, as the stepped clock reads it (less its start)
  double t_s = 0;
  bool delivered = false;  // the frame reached the session whole
  bool guidance_green = false, scene_green = false, arrow_shown = false;
  std::string left_status;  // the faulted camera's stream
  std::string not_ok;       // each stream that is not ok: "NAME: STATUS (REASON)"
  std::string guidance_reason;
};

// hl2ss-vlc with the drill held over the entry for 12 s: room for a fault and the recovery while it is green.
sim::Scenario holdingScenario() {
  sim::Scenario s = sim::loadScenario(sourceDir() / "resources/scenarios/hl2ss-vlc.json", sourceDir() / "resources").scenario;
  s.drill.hold_s = 12;
  s.duration_s = 40;
  return s;
}

bool sceneShowsGreen(const hl2ss::UnityScene& scene) {
  const std::array<float, 4> green = hl2ss::unityColourOf(streaming::ArrowState::green);
  for (const auto& [key, object] : scene.objects())
    if (object.active && object.rgba == green) return true;
  return false;
}

bool sceneShowsArrow(const hl2ss::UnityScene& scene) {
  for (const auto& [key, object] : scene.objects())
    if (object.active && object.type != "text") return true;
  return false;
}

class HeadsetRun {
 public:
  HeadsetRun() {
    addEmulatedSensors(emulator_, sim_, scenario_, emulatedSensors(scenario_, "hl2ss-vlc"));
    emulator_.addUnityScene();
  }
  ~HeadsetRun() {
    if (opened_.session) opened_.session->stop();
    if (sink_) sink_->stop();
    sim_.stop();
    emulator_.stop();
  }
  hl2ss::Emulator& emulator() { return emulator_; }

  // The session as serve opens it on `hl2ss:127.0.0.1/vlc`, on the emulator's ports and the stepped clock; throws
  // what openSession throws.
  void open() {
    emulator_.start();
    SessionRequest request;
    request.source = "hl2ss:127.0.0.1/vlc";
    request.touch_fiducials = scenario_.drill.touch_fiducials;  // the lab's protocol, as serve --touch gives it
    request.clock_ns = [this] { return clock_ns_.load(); };
    request.adjust_headset = [this](hl2ss::Hl2ssSourceOptions& o) {
      for (Port p : {Port::vlc_left_front, Port::vlc_right_front, Port::remote_configuration}) o.ports[p] = emulator_.port(p);
      o.voice = false;          // the operator's words go to the session at their time (next())
      o.first_backoff_s = 0.3;  // on the stepped clock: a lost stream stays lost for 300 ms at least
    };
    opened_ = openSession(request, plan_.plan);
    arrived_ = opened_.session->source().subscribe("stereo_ir", 4096);
    sink_ = std::make_unique<hl2ss::HologramSink>(hl2ss::HologramSinkOptions{
        .port = emulator_.port(Port::unity_message_queue), .clock_ns = [this] { return clock_ns_.load(); }});
    sink_->start();
    opened_.session->start();
    // Both cameras' streams open before the first frame: none is sent to one alone.
    for (Port p : {Port::vlc_left_front, Port::vlc_right_front}) ASSERT_TRUE(emulator_.waitForAccepted(p, 1, kWaitS));
    sim_.start();
  }

  // The next stereo frame: the clock set to its time, the operator's words given, `before_send` (the fault), the
  // frame sent and waited for when its stream can deliver it; then the session judged, the update published and the
  // scene read once applied. Nothing when the simulation is over.
  std::optional<Step> next(const std::function<void(double t_s)>& before_send) {
    while (auto item = frames_->pop(std::chrono::seconds(static_cast<int>(kWaitS)))) {
      const sensors::FrameHeader& header = sensors::headerOf(*item->frame);
      clock_ns_ = kClockStartNs + header.device_time_ns;
      const double t_s = static_cast<double>(header.device_time_ns) * 1e-9;
      if (const auto* event = std::get_if<sensors::EventRecord>(item->frame.get()); event && event->type == "command") {
        opened_.session->command(nlohmann::json::parse(event->json)["command"].get<std::string>(), "voice");
        continue;
      }
      if (!std::holds_alternative<sensors::StereoIrFrame>(*item->frame)) continue;
      before_send(t_s);
      const std::uint64_t connections = leftStatus().connections;
      const std::uint64_t left = emulator_.framesQueued(Port::vlc_left_front), right = emulator_.framesQueued(Port::vlc_right_front);
      sendEmulatedFrame(emulator_, sim_, kUtcOffsetTicks, item->stream, *item->frame, counts_);
      // On its way to the source when both cameras' frames went to a client.
      const bool deliverable = emulator_.framesQueued(Port::vlc_left_front) > left && emulator_.framesQueued(Port::vlc_right_front) > right;
      Step step;
      step.t_ns = header.device_time_ns;
      step.t_s = t_s;
      step.delivered = deliverable && awaitFrame(header.device_time_ns / 100, connections);
      judge(step);
      return step;
    }
    return std::nullopt;
  }

 private:
  const hl2ss::Hl2ssSource& headset() const { return dynamic_cast<const hl2ss::Hl2ssSource&>(opened_.session->source()); }
  hl2ss::Hl2ssStreamStatus leftStatus() const {
    for (const hl2ss::Hl2ssStreamStatus& s : headset().statuses())
      if (s.name == "vlc left-front") return s;
    ADD_FAILURE() << "no left-front stream";
    return {};
  }

  // The sent frame through the source and the navigator; false when its stream failed first (a connection the source
  // closed while the frame was on its way). A stream judged lost for its age alone may still be reading it.
  bool awaitFrame(std::int64_t ticks, std::uint64_t connections) {
    sensors::Source& source = opened_.session->source();
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(kWaitS);
    while (std::chrono::steady_clock::now() < deadline) {
      if (auto got = arrived_->pop(std::chrono::milliseconds(5))) {
        if (sensors::headerOf(*got->frame).device_time_ns / 100 != ticks) continue;  // an older one
        std::uint64_t published = 0;
        for (const sensors::StreamInfo& s : source.streams()) published += source.statistics(s.name).published;
        std::stop_source never;
        EXPECT_TRUE(opened_.session->waitProcessed(published, never.get_token()));
        return true;
      }
      if (leftStatus().connections != connections || emulator_.clients(Port::vlc_left_front) == 0 ||
          emulator_.clients(Port::vlc_right_front) == 0)
        return false;
    }
    ADD_FAILURE() << "a deliverable frame at " << ticks << " ticks never arrived";
    return false;
  }

  void judge(Step& step) {
    const navigation::SessionSnapshot snap = opened_.session->judgedSnapshot();
    const streaming::StreamUpdate update = streaming::guidanceUpdate(
        snap.update.guidance, snap.update.stage, snap.update.navigating, snap.session_s, snap.anchor_from_femur, snap.anchor_from_drill,
        streaming::femurFromArrow(plan_.plan.entry_mm, plan_.plan.direction));
    sink_->publish(update);
    EXPECT_TRUE(sink_->waitDelivered(kWaitS)) << "the hologram's update never reached the scene";
    const hl2ss::UnityScene scene = emulator_.unityScene();
    step.guidance_green = snap.update.guidance.head == guidance::Indicator::green && snap.update.guidance.shaft == guidance::Indicator::green;
    step.scene_green = sceneShowsGreen(scene);
    step.arrow_shown = sceneShowsArrow(scene);
    step.guidance_reason = snap.update.guidance.reason;
    for (const hl2ss::Hl2ssStreamStatus& s : headset().statuses()) {
      if (s.name == "vlc left-front") step.left_status = s.status;
      if (s.status != "ok") step.not_ok += s.name + ": " + s.status + " (" + s.reason + ") ";
    }
  }

  plan::LoadedPlan plan_ = plan::loadPlan(sourceDir() / "plans/demo.plan.json");
  sim::Scenario scenario_ = holdingScenario();
  sim::SimSource sim_{scenario_, {.realtime = false}};
  std::shared_ptr<sensors::FrameQueue> frames_ = sim_.subscribeAll(64, sensors::Overflow::block);
  hl2ss::Emulator emulator_{{.port_base = 0, .utc_offset_ticks = kUtcOffsetTicks}};
  std::atomic<std::int64_t> clock_ns_{kClockStartNs};
  OpenedSession opened_;
  std::unique_ptr<hl2ss::HologramSink> sink_;
  std::shared_ptr<sensors::FrameQueue> arrived_;
  EmulatedCounts counts_;
};

class HeadsetFault : public ::testing::TestWithParam<Fault> {};

TEST_P(HeadsetFault, NeverGreenOnALostOrDoubtfulStreamAndRecovers) {
  const Fault fault = GetParam();
  HeadsetRun run;
  run.open();
  std::vector<Step> steps;
  bool injected = false, cleared = false;
  auto inject = [&](double t_s) {
    if (!injected && t_s >= kFaultAtS) {
      injected = true;
      switch (fault) {
        case Fault::kill: run.emulator().disconnectClients(Port::vlc_left_front); break;
        case Fault::stall: run.emulator().setFault(Port::vlc_left_front, {.stall = true}); break;
        case Fault::truncate: run.emulator().setFault(Port::vlc_left_front, {.truncate = true}); break;
        case Fault::corrupt: run.emulator().setFault(Port::vlc_left_front, {.corrupt = true}); break;
        case Fault::nan_pose: run.emulator().setFault(Port::vlc_left_front, {.nan_pose = true}); break;
        case Fault::unlocated: run.emulator().setFault(Port::vlc_left_front, {.invalid_pose = true}); break;
      }
    }
    if (injected && !cleared && t_s >= kFaultAtS + kStallS) {  // the persistent faults end after 2 s
      cleared = true;
      run.emulator().setFault(Port::vlc_left_front, {});
    }
  };
  while (auto step = run.next(inject)) steps.push_back(*step);
  ASSERT_TRUE(injected) << "the simulation ended before the fault";

  // Green only on a frame the plan allows (100 ms old at most), and grey everywhere 200 ms after the last one.
  std::int64_t last_delivered_ns = -1'000'000'000;
  bool was_green_before = false, green_after = false, grey_after_fault = false;
  for (const Step& s : steps) {
    if (s.delivered) last_delivered_ns = s.t_ns;
    const std::int64_t age_ns = s.t_ns - last_delivered_ns;  // as the session's and the source's clock see it
    const double age_s = static_cast<double>(age_ns) * 1e-9;
    if (s.guidance_green || s.scene_green) {
      EXPECT_LE(age_ns, kMaxPoseAgeNs) << nameOf(fault) << ": green at " << s.t_s << " s on a frame " << age_s << " s old";
    }
    if (age_ns >= kGreyWithinNs) {
      grey_after_fault |= s.t_s >= kFaultAtS;
      EXPECT_FALSE(s.guidance_green || s.scene_green) << nameOf(fault) << ": green at " << s.t_s << " s";
      // Named: a stream that is not ok, with its reason.
      EXPECT_NE(s.not_ok.find(" ("), std::string::npos) << nameOf(fault) << ": every stream 'ok' " << age_s << " s after the last frame";
      EXPECT_EQ(s.not_ok.find("()"), std::string::npos) << nameOf(fault) << ": a status without its reason: " << s.not_ok;
    }
    if (s.t_s < kFaultAtS) was_green_before |= s.guidance_green && s.scene_green;
    if (s.t_s > kFaultAtS + kStallS + 0.5) green_after |= s.guidance_green && s.scene_green && s.left_status == "ok";
  }
  if (::testing::Test::HasFailure())  // what led to it, for the log
    for (const Step& s : steps)
      if (s.t_s < 1.0 || (s.t_s > kFaultAtS - 0.1 && s.t_s < kFaultAtS + 0.5))
        std::cout << nameOf(fault) << " " << s.t_s << " s: delivered " << s.delivered << ", green " << s.guidance_green << s.scene_green
                  << ", streams not ok [" << s.not_ok << "], guidance: " << s.guidance_reason << '\n';
  EXPECT_TRUE(was_green_before) << nameOf(fault) << ": never green before the fault (the test proves nothing)";
  EXPECT_TRUE(green_after) << nameOf(fault) << ": never green again after the fault";
  const bool loses_stream = fault != Fault::nan_pose && fault != Fault::unlocated;
  EXPECT_EQ(grey_after_fault, loses_stream) << nameOf(fault);
  if (!loses_stream) {
    // A frame whose head pose is NaN or unlocated cannot be placed: grey at once, the arrow taken off the headset.
    const std::string named = fault == Fault::nan_pose ? "headset: bad_frame" : "headset: not_located";
    for (const Step& s : steps) {
      if (s.t_s < kFaultAtS || s.t_s >= kFaultAtS + kStallS) continue;
      EXPECT_FALSE(s.guidance_green || s.scene_green || s.arrow_shown) << nameOf(fault) << ": shown at " << s.t_s << " s";
      EXPECT_NE(s.guidance_reason.find(named), std::string::npos) << nameOf(fault) << " at " << s.t_s << " s: " << s.guidance_reason;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Faults, HeadsetFault,
                         ::testing::Values(Fault::kill, Fault::stall, Fault::truncate, Fault::corrupt, Fault::nan_pose, Fault::unlocated),
                         [](const ::testing::TestParamInfo<Fault>& p) { return std::string(nameOf(p.param)); });

// With its PV asked for, the session starts with the PV already placed on the rig (its first frames and the rig's
// poses place it, as `rec capture` waits for it): the navigator has holo_from_pv from its first frame on, and with
// it the PV calibration's distortion in every PV frame.
TEST(HeadsetPv, TheSessionStartsWithThePvPlacedOnTheRig) {
  sim::Scenario scenario = sim::loadScenario(sourceDir() / "resources/scenarios/hl2ss-cube.json", sourceDir() / "resources").scenario;
  sim::SimSource sim(scenario, {.realtime = false});
  hl2ss::Emulator emulator({.port_base = 0, .utc_offset_ticks = kUtcOffsetTicks});
  addEmulatedSensors(emulator, sim, scenario, emulatedSensors(scenario, "hl2ss-cube"));
  emulator.start();
  auto frames = sim.subscribeAll(64, sensors::Overflow::block);
  std::jthread feeder([&](std::stop_token stop) {  // the headset streams from its first client on
    while (!stop.stop_requested() && !emulator.waitForFirstClient(0.05)) {
    }
    sim.start();
    EmulatedCounts counts;
    while (!stop.stop_requested())
      if (auto item = frames->pop(std::chrono::milliseconds(50))) sendEmulatedFrame(emulator, sim, kUtcOffsetTicks, item->stream, *item->frame, counts);
  });
  SessionRequest request;
  request.source = "hl2ss:127.0.0.1/ahat,pv";
  request.touch_fiducials = scenario.drill.touch_fiducials;
  request.adjust_headset = [&](hl2ss::Hl2ssSourceOptions& o) {
    for (Port p : {Port::ahat, Port::pv, Port::remote_configuration}) o.ports[p] = emulator.port(p);
    o.voice = false;
    o.stall_s = 60;  // fed as fast as the simulator renders, not at the sensors' rates
  };
  const OpenedSession opened = openSession(request, plan::loadPlan(sourceDir() / "plans/demo.plan.json").plan);
  const navigation::RigCalibration rig = navigation::rigCalibrationFromMetadata(opened.recording_metadata_json, "the session");
  EXPECT_FALSE(rig.missing.count("holo_from_pv"));
  const geometry::Rigid3& published = sim.calibration().holo_from_pv;
  EXPECT_LT(geometry::translationDistance(rig.holo_from_pv, published), 0.1) << "the head pose's noise, averaged";
  EXPECT_LT(geometry::rotationDistance(rig.holo_from_pv, published) * 180 / M_PI, 0.02);
  opened.session->stop();
  feeder.request_stop();
}

// A calibration reply 4 bytes short: the session is refused before it starts, naming the headset and the reply.
TEST(HeadsetCalibration, AShortReplyRefusesTheSession) {
  HeadsetRun run;
  run.emulator().setFault(Port::vlc_right_front, {.short_calibration = true});
  try {
    run.open();
    FAIL() << "a session on a short calibration";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("hl2ss:127.0.0.1/vlc"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("VLC right-front calibration (4915280 bytes)"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace hipnav::setup
