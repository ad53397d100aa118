// The hl2ss client against the emulator on loopback: the simulator's AHAT frames served as a HoloLens 2 serves them
// and received by Hl2ssSource arrive bit for bit, with the device's calibration, clock and per-frame pose, and give
// the ToF tracker the same output frame for frame as the simulator's own frames; stalls, drops, broken packets,
// a short calibration and bad poses each end in a named status, never in a pose reported as good. The stall test
// steps the source's clock; the others wait on the frames themselves, never on a sleep.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <atomic>
#include <iostream>
#include <map>
#include <thread>

#include <nlohmann/json.hpp>

#include "base/error.h"
#include "devices/hl2ss/emulator.h"
#include "devices/hl2ss/source.h"
#include "model/ir_target.h"
#include "sim/operating_room.h"
#include "sim/scenario.h"
#include "support/temp_dir.h"
#include "tracking/ir/stereo_tracker.h"
#include "tracking/ir/tof_tracker.h"

namespace hipnav::devices::hl2ss {
namespace {

using hipnav::testing::sourceDir;
using ::testing::HasSubstr;

constexpr auto kWait = std::chrono::seconds(10);  // a bound on a hang, never a pace
constexpr std::uint64_t kUtcOffsetTicks = 133'000'000'000'000'000ull;  // QPC 0 is late 2022 in FILETIME

// The PV's pinhole with a distortion as a HoloLens 2's PV calibration gives it (the simulator renders none): what the
// headset's mode-2 reply carries and each frame's intrinsics must then have.
sensors::PinholeIntrinsics pvWithDistortion(sensors::PinholeIntrinsics k) {
  k.distortion = {-0.0521, 0.0213, 0.0011, -0.0007, 0.0034};
  return k;
}

// A scenario whose headset has a HoloLens 2 AHAT, and an emulator serving that sensor with the simulator's calibration.
struct Rig {
  sim::Scenario scenario = sim::loadScenario(sourceDir() / "resources/scenarios/pv-calibration.json", sourceDir() / "resources").scenario;
  sim::OperatingRoom room{scenario};
  std::atomic<std::int64_t> clock_ns{1'000'000'000};
  std::unique_ptr<Emulator> emulator;
  std::unique_ptr<Hl2ssSource> source;
  // Where the headset's world is against our anchor (arbitrary: where the app started); the poses sent carry it.
  geometry::Rigid3 world_from_anchor;

  explicit Rig(bool stepped_clock = false, bool voice = false, bool pv = false, double stall_s = 0.2,
               VideoProfile ahat_profile = VideoProfile::raw) {
    emulator = std::make_unique<Emulator>(EmulatorOptions{.port_base = 0, .utc_offset_ticks = kUtcOffsetTicks});
    const sensors::TofFrame first = room.renderTof(0);
    emulator->addAhat(ahatCalibrationOf(*first.unprojection, room.publishedCalibration().holo_from_tof.inverse()));
    if (voice) emulator->addVoice();
    if (pv) emulator->addPv(scenario.pv_camera.width, scenario.pv_camera.height, pvCalibrationOf(pvWithDistortion(room.pvIntrinsics())));
    emulator->start();
    Hl2ssSourceOptions o;
    o.ports = {{Port::ahat, emulator->port(Port::ahat)}, {Port::remote_configuration, emulator->port(Port::remote_configuration)}};
    o.voice = voice;
    if (voice) o.ports[Port::voice_input] = emulator->port(Port::voice_input);
    o.pv = pv;
    if (pv) o.ports[Port::pv] = emulator->port(Port::pv);
    o.stall_s = stall_s;
    o.ahat_profile = ahat_profile;
    if (stepped_clock) {
      o.clock_ns = [this] { return clock_ns.load(); };
      o.first_backoff_s = 30;  // a lost stream stays lost while the test looks (stop() ends the wait)
    }
    source = std::make_unique<Hl2ssSource>(o);
  }
  // Frame k of the simulator's AHAT, sent with the headset's pose at its instant.
  sensors::TofFrame send(std::uint64_t k) {
    sensors::TofFrame f = room.renderTof(k);
    const sensors::PoseRecord pose = room.headsetPoseAt(static_cast<double>(f.header.device_time_ns) * 1e-9, k);
    emulator->sendAhat(ahatFrameOf(f), static_cast<std::uint64_t>(f.header.device_time_ns / 100), world_from_anchor * pose.dst_from_src);
    return f;
  }
  // Starts the source and waits for its stream connection (not for any time to pass).
  std::shared_ptr<sensors::FrameQueue> start(const std::string& stream = "tof") {
    auto queue = source->subscribe(stream, 1000, sensors::Overflow::block);
    source->start();
    EXPECT_TRUE(emulator->waitForAccepted(Port::ahat, 1, 10.0)) << source->statuses()[0].reason;
    return queue;
  }
  // Sends frames from `first` on until one arrives (a reconnecting source misses those sent meanwhile); returns the
  // received frame after checking that it is one of those sent, whole.
  sensors::TofFrame sendUntilReceived(sensors::FrameQueue& queue, std::uint64_t first) {
    std::map<std::int64_t, sensors::TofFrame> sent;
    for (std::uint64_t k = first; k < first + 500; ++k) {
      sensors::TofFrame f = send(k);
      sent.emplace(f.header.device_time_ns / 100, std::move(f));
      if (auto got = queue.pop(std::chrono::milliseconds(20))) {
        auto frame = std::get<sensors::TofFrame>(*got->frame);
        const auto it = sent.find(frame.header.device_time_ns / 100);
        EXPECT_TRUE(it != sent.end()) << "a frame that was not sent whole, at " << frame.header.device_time_ns << " ns";
        if (it != sent.end()) EXPECT_TRUE(frame.depth_mm.data == it->second.depth_mm.data);
        return frame;
      }
    }
    ADD_FAILURE() << "no frame arrived: " << source->statuses()[0].status << ": " << source->statuses()[0].reason;
    return {};
  }
};

// PV frame j as the headset sends it: the image, its intrinsics in the metadata, and its own pose (the head's and
// the device's placement of the PV on it).
sensors::ColorFrame sendPv(Rig& rig, std::uint64_t j) {
  sensors::ColorFrame f = rig.room.renderPv(j);
  const double t = static_cast<double>(f.header.device_time_ns) * 1e-9;
  const geometry::Rigid3 world_from_pv =
      rig.world_from_anchor * rig.room.headsetPoseAt(t, 1000 + j).dst_from_src * rig.room.publishedCalibration().holo_from_pv;
  rig.emulator->sendPv(f.rgb, pvMetadataOf(f.intrinsics), static_cast<std::uint64_t>(f.header.device_time_ns / 100), world_from_pv);
  return f;
}

// The map is what the calibration carries: the same rays wherever the device has one (outside the valid circle
// the device sends 0 and the map has nothing to use).
bool sameRaysWhereValid(const sensors::UnprojectionMap& a, const sensors::UnprojectionMap& b) {
  if (a.valid_centre_col != b.valid_centre_col || a.valid_centre_row != b.valid_centre_row || a.valid_radius_px != b.valid_radius_px ||
      a.depth_along_ray != b.depth_along_ray)
    return false;
  for (int r = 0; r < a.u.height; ++r)
    for (int c = 0; c < a.u.width; ++c)
      if (a.isValidPixel(r, c) && (a.u.at(r, c) != b.u.at(r, c) || a.v.at(r, c) != b.v.at(r, c))) return false;
  return true;
}

const Hl2ssStreamStatus& ahatStatus(const std::vector<Hl2ssStreamStatus>& all) { return all.at(0); }

TEST(Hl2ssLive, TheEmulatedAhatArrivesBitForBitAndTracksAsTheSimulatorsFrames) {
  Rig rig;
  auto tof = rig.start();
  auto poses = rig.source->subscribe("headset", 1000, sensors::Overflow::block);
  std::vector<model::IrTargetDefinition> targets;
  for (const auto& t : rig.scenario.ir_targets) targets.push_back(t.definition);
  tracking::ir::TofTargetTracker offline(targets), live(targets);
  int tracked = 0;
  for (std::uint64_t k = 0; k < 30; ++k) {
    const sensors::TofFrame sent = rig.send(k);
    const auto got = tof->pop(kWait);
    ASSERT_TRUE(got) << ahatStatus(rig.source->statuses()).reason;
    const auto& frame = std::get<sensors::TofFrame>(*got->frame);
    EXPECT_EQ(frame.header.sequence, k);
    EXPECT_EQ(frame.header.device_time_ns, sent.header.device_time_ns / 100 * 100);  // ticks are 100 ns
    EXPECT_TRUE(frame.depth_mm.data == sent.depth_mm.data) << "frame " << k;
    EXPECT_TRUE(frame.reflectivity.data == sent.reflectivity.data) << "frame " << k;
    EXPECT_EQ(frame.sensor, sent.sensor);
    ASSERT_TRUE(frame.unprojection);
    if (k == 0) EXPECT_TRUE(sameRaysWhereValid(*frame.unprojection, *sent.unprojection));
    const auto a = offline.track(sent), b = live.track(frame);
    ASSERT_EQ(a.targets.size(), b.targets.size());
    for (std::size_t i = 0; i < a.targets.size(); ++i) {
      EXPECT_EQ(a.targets[i].status, b.targets[i].status) << k;
      EXPECT_TRUE(a.targets[i].sensor_from_target.matrix() == b.targets[i].sensor_from_target.matrix()) << "frame " << k;
      tracked += a.targets[i].status == tracking::ir::TargetStatus::ok;
    }
    // The frame's pose, as the headset's, at the frame's own instant.
    const auto pose = poses->pop(kWait);
    ASSERT_TRUE(pose);
    const auto& record = std::get<sensors::PoseRecord>(*pose->frame);
    EXPECT_EQ(record.status, "ok");
    EXPECT_EQ(record.header.device_time_ns, frame.header.device_time_ns);
    const sensors::PoseRecord truth = rig.room.headsetPoseAt(static_cast<double>(sent.header.device_time_ns) * 1e-9, k);
    EXPECT_LT(geometry::translationDistance(record.dst_from_src, truth.dst_from_src), 1e-3);  // float on the wire
  }
  EXPECT_GT(tracked, 30) << "the femur's and the plate's targets are seen";
  EXPECT_EQ(rig.source->utcOffsetTicks(), kUtcOffsetTicks);
  ASSERT_TRUE(rig.source->holoFromTof());
  EXPECT_LT(geometry::translationDistance(*rig.source->holoFromTof(), rig.room.publishedCalibration().holo_from_tof), 1e-3);
  const Hl2ssStreamStatus s = ahatStatus(rig.source->statuses());
  EXPECT_EQ(s.status, "ok");
  EXPECT_EQ(s.frames, 30u);
  ASSERT_TRUE(s.clock_offset_ms);  // arrival against capture: the frames were rendered long after their sim time
}

TEST(Hl2ssSpec, EachSensorMayNameItsProfile) {
  const Hl2ssSourceOptions o = parseHl2ssSpec("hl2ss:10.0.0.7:4800/ahat,vlc:h265,pv:h264-high");
  EXPECT_EQ(o.host, "10.0.0.7");
  EXPECT_EQ(o.port_base, 4800);
  EXPECT_TRUE(o.ahat && o.vlc && o.pv);
  EXPECT_EQ(o.ahat_profile, VideoProfile::raw);
  EXPECT_EQ(o.vlc_profile, VideoProfile::h265_main);
  EXPECT_EQ(o.pv_profile, VideoProfile::h264_high);
  EXPECT_EQ(parseHl2ssSpec("hl2ss:h/ahat:h264").ahat_profile, VideoProfile::h264_main);
  EXPECT_EQ(parseHl2ssSpec("hl2ss:h/ahat:h264-base").ahat_profile, VideoProfile::h264_base);
  EXPECT_EQ(parseHl2ssSpec("hl2ss:h/ahat:raw").ahat_profile, VideoProfile::raw);
  EXPECT_THROW(parseHl2ssSpec("hl2ss:h/ahat:"), InvalidInput);
  EXPECT_THROW(parseHl2ssSpec("hl2ss:h/vlc:H264"), InvalidInput);
}

// The AHAT's H.264 profile: depth and brightness in one picture through libx264 and libavcodec. Every frame sent
// arrives, its depth in 4 mm steps within the codec's loss. The IR tracker refuses such frames; allowed to track
// them (to measure what the profile costs: docs/hl2ss.md) it is never ok here on a pose further from the truth than
// the error it predicts for it.
TEST(Hl2ssLive, TheAhatThroughH264ArrivesInFourMillimetreStepsAndItsPosesNeverBeyondTheirPredictedError) {
  Rig rig(false, false, false, 0.2, VideoProfile::h264_main);
  auto tof = rig.start();
  std::vector<model::IrTargetDefinition> targets;
  for (const auto& t : rig.scenario.ir_targets) targets.push_back(t.definition);
  tracking::ir::TofTrackerOptions measuring;
  measuring.max_depth_step_mm = 4;
  tracking::ir::TofTargetTracker live(targets, measuring), offline(targets), guarded(targets);
  int ok_raw = 0, ok_coded = 0;
  double depth_error_sum = 0;
  std::size_t depth_pixels = 0;
  for (std::uint64_t k = 0; k < 40; ++k) {
    const sensors::TofFrame sent = rig.send(k);
    const auto got = tof->pop(kWait);
    ASSERT_TRUE(got) << ahatStatus(rig.source->statuses()).reason;
    const auto& frame = std::get<sensors::TofFrame>(*got->frame);
    EXPECT_EQ(frame.header.sequence, k);
    for (std::size_t i = 0; i < sent.depth_mm.data.size(); ++i)
      if (sent.depth_mm.data[i] > 0 && sent.depth_mm.data[i] < 1020) {
        depth_error_sum += std::abs(frame.depth_mm.data[i] - sent.depth_mm.data[i] / 4 * 4);
        ++depth_pixels;
        ASSERT_EQ(frame.depth_mm.data[i] % 4, 0) << "pixel " << i << " is not in 4 mm steps";
      }
    const sim::Truth truth = rig.room.truth(static_cast<double>(sent.header.device_time_ns) * 1e-9);
    const auto coded = live.track(frame), raw = offline.track(sent);
    for (const tracking::ir::TargetPose& t : guarded.track(frame).targets) {
      EXPECT_NE(t.status, tracking::ir::TargetStatus::ok) << "a coded frame tracked by default";
      EXPECT_NE(t.reason.find("4 mm steps"), std::string::npos) << t.reason;
    }
    for (std::size_t i = 0; i < coded.targets.size(); ++i) {
      ok_raw += raw.targets[i].status == tracking::ir::TargetStatus::ok;
      const tracking::ir::TargetPose& t = coded.targets[i];
      if (t.status != tracking::ir::TargetStatus::ok) continue;
      ++ok_coded;
      const geometry::Rigid3 true_pose = truth.world_from_tof.inverse() * truth.world_from_ir_target.at(t.target);
      EXPECT_LE(geometry::translationDistance(t.sensor_from_target, true_pose), t.predicted_error_mm)
          << t.target << " in frame " << k << ": ok beyond its predicted error";
    }
  }
  ASSERT_GT(depth_pixels, 0u);
  EXPECT_LT(depth_error_sum / static_cast<double>(depth_pixels), 4.0) << "mean depth error beyond the 4 mm step, mm";
  EXPECT_GT(ok_raw, 40) << "the raw frames track (the scene is seen)";
  EXPECT_LT(ok_coded, ok_raw) << "4 mm depth steps cost the tracker nothing?";
  std::printf("AHAT H.264: %d of %d target poses ok (raw: %d), mean depth error %.2f mm beyond the 4 mm steps\n", ok_coded,
              static_cast<int>(2 * 40), ok_raw, depth_error_sum / static_cast<double>(depth_pixels));
}

// Stepped clock: a stream without a packet for 200 ms is lost at that instant, not a moment later.
TEST(Hl2ssLive, AStalledStreamIsLostWhenTwoHundredMillisecondsHavePassed) {
  Rig rig(/*stepped_clock=*/true);
  auto tof = rig.start();
  rig.send(0);
  ASSERT_TRUE(tof->pop(kWait));
  EXPECT_EQ(ahatStatus(rig.source->statuses()).status, "ok");
  rig.emulator->setFault(Port::ahat, {.stall = true});
  rig.send(1);  // not sent
  rig.clock_ns += 199'000'000;
  EXPECT_EQ(ahatStatus(rig.source->statuses()).status, "ok");
  rig.clock_ns += 2'000'000;
  const Hl2ssStreamStatus s = ahatStatus(rig.source->statuses());
  EXPECT_EQ(s.status, "lost");
  EXPECT_THAT(s.reason, HasSubstr("no frame for 201 ms"));
  // As the window's Sources table shows it.
  const std::vector<sensors::DeviceStatus> shown = rig.source->deviceStatuses();
  ASSERT_EQ(shown.size(), 1u);  // voice off here
  EXPECT_EQ(shown[0].name, "hl2ss ahat");
  EXPECT_EQ(shown[0].status, "lost");
}

// The emulator drops the connection: the source reconnects by itself and the next frames flow again.
TEST(Hl2ssLive, ADroppedStreamReconnectsAndResumes) {
  Rig rig;
  auto tof = rig.start();
  rig.sendUntilReceived(*tof, 0);
  rig.emulator->disconnectClients(Port::ahat);
  ASSERT_TRUE(rig.emulator->waitForAccepted(Port::ahat, 2, 10.0)) << ahatStatus(rig.source->statuses()).reason;
  rig.sendUntilReceived(*tof, 1);
  const Hl2ssStreamStatus s = ahatStatus(rig.source->statuses());
  EXPECT_GE(s.connections, 2u);
  EXPECT_EQ(s.status, "ok");
}

// A truncated packet, then one whose size field says 1 GiB: each ends the connection; the stream comes back on a
// fresh connection, and no frame is made of the broken bytes (every frame that arrives is one sent whole).
TEST(Hl2ssLive, TruncatedAndCorruptedPacketsEndTheConnectionAndTheStreamComesBack) {
  for (const StreamFault fault : {StreamFault{.truncate = true}, StreamFault{.corrupt = true}}) {
    Rig rig;
    auto tof = rig.start();
    rig.sendUntilReceived(*tof, 0);
    rig.emulator->setFault(Port::ahat, fault);
    rig.send(1);  // broken
    ASSERT_TRUE(rig.emulator->waitForAccepted(Port::ahat, 2, 10.0)) << ahatStatus(rig.source->statuses()).reason;
    const sensors::TofFrame after = rig.sendUntilReceived(*tof, 2);
    EXPECT_GT(after.header.device_time_ns / 100, rig.room.renderTof(1).header.device_time_ns / 100);
    EXPECT_GE(ahatStatus(rig.source->statuses()).connections, 2u);
  }
}

// The wearer says a workflow phrase: it comes out on "voice" as the command event the window and recordings take,
// stamped with its start on the device's clock; a phrase the workstation did not register is not heard.
TEST(Hl2ssLive, ASpokenWorkflowPhraseBecomesACommandEvent) {
  Rig rig(/*stepped_clock=*/false, /*voice=*/true);
  auto voice = rig.start("voice");
  ASSERT_TRUE(rig.emulator->waitForVoiceClients(1, 10.0)) << rig.source->statuses().at(1).reason;
  const std::uint64_t at_12_s = kUtcOffsetTicks + 120'000'000;  // 12 s on the device's clock, in UTC
  rig.emulator->say("hello", at_12_s);
  rig.emulator->say("touch", at_12_s);
  const auto got = voice->pop(kWait);
  ASSERT_TRUE(got) << rig.source->statuses().at(1).status << ": " << rig.source->statuses().at(1).reason;
  const auto& event = std::get<sensors::EventRecord>(*got->frame);
  EXPECT_EQ(event.type, "command");
  EXPECT_EQ(nlohmann::json::parse(event.json)["command"], "touch");
  EXPECT_EQ(nlohmann::json::parse(event.json)["source"], "voice");
  EXPECT_EQ(event.header.device_time_ns, 12'000'000'000);
  EXPECT_EQ(rig.source->statuses().at(1).name, "voice");
  EXPECT_EQ(rig.source->statuses().at(1).frames, 1u);
}

// NaN and all-zero poses: the frame comes, its pose record is not ok (the trackers then hold the frame unanchored).
TEST(Hl2ssLive, BadAndMissingPosesAreNeverOk) {
  Rig rig;
  auto poses = rig.start("headset");
  rig.emulator->setFault(Port::ahat, {.nan_pose = true});
  rig.send(0);
  rig.emulator->setFault(Port::ahat, {.invalid_pose = true});
  rig.send(1);
  rig.emulator->setFault(Port::ahat, {});
  rig.send(2);
  std::vector<std::string> statuses;
  for (int i = 0; i < 3; ++i) {
    const auto got = poses->pop(kWait);
    ASSERT_TRUE(got);
    statuses.push_back(std::get<sensors::PoseRecord>(*got->frame).status);
  }
  EXPECT_THAT(statuses, ::testing::ElementsAre("bad_frame", "not_located", "ok"));
  EXPECT_EQ(ahatStatus(rig.source->statuses()).not_located, 2u);
}

// A calibration reply 4 bytes short: bad_calibration, with how many bytes came.
TEST(Hl2ssLive, AShortCalibrationIsNamed) {
  Rig rig;
  rig.emulator->setFault(Port::ahat, {.short_calibration = true});
  rig.source->start();
  ASSERT_TRUE(rig.source->waitForStatuses([](const auto& all) { return all.at(0).status != "connecting"; }, 10.0));
  const Hl2ssStreamStatus s = ahatStatus(rig.source->statuses());
  EXPECT_EQ(s.status, "lost");
  EXPECT_THAT(s.reason, HasSubstr("after 4194388 of 4194392 bytes"));
}

// The PV stream with the AHAT beside it: each PV frame arrives as a colour frame with the intrinsics of its own
// metadata and the image through NV12 (within the chroma's loss), and from the frames' own poses against the rig's
// (interpolated to the PV frame's time) the source places the PV camera on the rig as the device does.
TEST(Hl2ssLive, PvFramesArriveWithTheirIntrinsicsAndThePvIsPlacedOnTheRig) {
  // The test feeds the streams by turns, so neither is a steady 30 or 45 Hz: no stall is judged.
  Rig rig(/*stepped_clock=*/false, /*voice=*/false, /*pv=*/true, /*stall_s=*/60);
  rig.world_from_anchor = geometry::Rigid3(Eigen::AngleAxisd(2.0, Eigen::Vector3d(0.2, 1, -0.4).normalized()).toRotationMatrix(), {1500, -300, 800});
  auto pv = rig.source->subscribe("pv", 100, sensors::Overflow::block);
  rig.start();
  ASSERT_TRUE(rig.emulator->waitForAccepted(Port::pv, 1, 10.0)) << rig.source->statuses().at(1).reason;
  std::uint64_t ahat = 0;
  double ahat_t = -1;
  for (std::uint64_t j = 0; j < 12; ++j) {
    // The AHAT's frames up to past the PV frame's time first, received, so its placement has the rig's poses around it.
    const double t_pv = static_cast<double>(j) / rig.room.pvRateHz();
    while (ahat_t <= t_pv) ahat_t = static_cast<double>(rig.send(ahat++).header.device_time_ns) * 1e-9;
    ASSERT_TRUE(rig.source->waitForStatuses([&](const auto& all) { return all.at(0).frames >= ahat; }, 10.0));
    const sensors::ColorFrame sent = sendPv(rig, j);
    const auto got = pv->pop(kWait);
    ASSERT_TRUE(got) << rig.source->statuses().at(1).reason;
    const auto& frame = std::get<sensors::ColorFrame>(*got->frame);
    sensors::PinholeIntrinsics expected = sent.intrinsics;
    expected.distortion = pvDistortionOf(pvCalibrationOf(pvWithDistortion(sent.intrinsics)));  // float32 on the wire
    EXPECT_EQ(frame.intrinsics, expected);
    EXPECT_NEAR(frame.intrinsics.distortion[0], -0.0521, 1e-7) << "the calibration's distortion, in our k1 k2 p1 p2 k3 order";
    EXPECT_NEAR(frame.intrinsics.distortion[2], 0.0011, 1e-7);
    EXPECT_NEAR(frame.intrinsics.distortion[4], 0.0034, 1e-7);
    EXPECT_EQ(frame.header.device_time_ns, sent.header.device_time_ns / 100 * 100);
    double diff = 0;
    for (std::size_t i = 0; i < sent.rgb.data.size(); ++i) diff += std::abs(int(sent.rgb.data[i]) - int(frame.rgb.data[i]));
    EXPECT_LT(diff / static_cast<double>(sent.rgb.data.size()), 2.0) << "mean grey-level difference, frame " << j;
  }
  const Hl2ssRig r = rig.source->rig();
  ASSERT_TRUE(r.holo_from_pv) << "10 frames place the PV";
  const geometry::Rigid3& published = rig.room.publishedCalibration().holo_from_pv;
  const double mm = geometry::translationDistance(*r.holo_from_pv, published), deg = geometry::rotationDistance(*r.holo_from_pv, published) * 180 / M_PI;
  EXPECT_LT(mm, 0.1) << "the head pose's 0.1 mm noise, averaged";
  EXPECT_LT(deg, 0.02);
  std::cout << "PV placed on the rig " << mm << " mm, " << deg << " deg from the device's own placement\n";
  EXPECT_THAT(rigCalibrationJson(r), HasSubstr("\"holo_from_pv\""));
}

// A scenario whose headset has a HoloLens 2's front pair (upright, as the client turns it), served by the emulator
// with the published calibration as the headset's VLC calibrations; the source asks for the pair alone.
struct VlcRig {
  sim::Scenario scenario = sim::loadScenario(sourceDir() / "resources/scenarios/hl2ss-vlc.json", sourceDir() / "resources").scenario;
  sim::OperatingRoom room{scenario};
  std::unique_ptr<Emulator> emulator;
  std::unique_ptr<Hl2ssSource> source;

  VlcRig() {
    emulator = std::make_unique<Emulator>(EmulatorOptions{.port_base = 0, .utc_offset_ticks = kUtcOffsetTicks});
    const geometry::Rigid3 left_from_holo = room.publishedCalibration().holo_from_stereo_left.inverse();
    emulator->addVlc(Port::vlc_left_front, vlcCalibrationOf(room.stereoIntrinsics(), left_from_holo, Port::vlc_left_front));
    emulator->addVlc(Port::vlc_right_front, vlcCalibrationOf(room.stereoIntrinsics(), rightFromLeft() * left_from_holo, Port::vlc_right_front));
    emulator->start();
    Hl2ssSourceOptions o;
    o.ahat = false;
    o.vlc = true;
    o.voice = false;
    for (const Port p : {Port::vlc_left_front, Port::vlc_right_front, Port::remote_configuration}) o.ports[p] = emulator->port(p);
    source = std::make_unique<Hl2ssSource>(o);
  }
  geometry::Rigid3 rightFromLeft() const { return geometry::Rigid3::translation({-scenario.stereo.baseline_mm, 0, 0}); }
  // Frame k of the simulator's pair, each camera's image sent sideways with the headset's pose (by default both).
  sensors::StereoIrFrame send(std::uint64_t k, std::vector<Port> cameras = {Port::vlc_left_front, Port::vlc_right_front}) {
    sensors::StereoIrFrame f = room.renderStereo(k);
    const auto ticks = static_cast<std::uint64_t>(f.header.device_time_ns / 100);
    const sensors::PoseRecord pose = room.headsetPoseAt(static_cast<double>(f.header.device_time_ns) * 1e-9, k);
    for (const Port p : cameras)
      emulator->sendVlc(p, {sidewaysImage(p == Port::vlc_left_front ? f.left : f.right, p), ticks, 0, 0}, ticks, pose.dst_from_src);
    return f;
  }
  // Blocks until the camera's stream has received n frames.
  void waitForFrames(std::size_t camera, std::uint64_t n) {
    EXPECT_TRUE(source->waitForStatuses([&](const auto& all) { return all.at(camera).frames >= n; }, 10.0)) << source->statuses().at(camera).reason;
  }
  std::shared_ptr<sensors::FrameQueue> start(const std::string& stream = "stereo_ir") {
    auto queue = source->subscribe(stream, 1000, sensors::Overflow::block);
    source->start();
    for (const Port p : {Port::vlc_left_front, Port::vlc_right_front})
      EXPECT_TRUE(emulator->waitForAccepted(p, 1, 10.0)) << source->statuses().at(0).reason;
    return queue;
  }
};

bool nearPose(const geometry::Rigid3& a, const geometry::Rigid3& b, double mm) {
  return geometry::translationDistance(a, b) < mm && geometry::rotationDistance(a, b) < 1e-6;
}

TEST(Hl2ssLive, TheEmulatedFrontPairArrivesUprightAndTracksAsTheSimulatorsPair) {
  VlcRig rig;
  auto stereo = rig.start();
  auto poses = rig.source->subscribe("headset", 1000, sensors::Overflow::block);
  std::vector<model::IrTargetDefinition> targets;
  for (const auto& t : rig.scenario.ir_targets) targets.push_back(t.definition);
  tracking::ir::StereoTargetTracker offline(targets), live(targets);
  int tracked = 0;
  for (std::uint64_t k = 30; k < 60; ++k) {  // the drill is in view from 1 s on
    const sensors::StereoIrFrame sent = rig.send(k);
    const auto got = stereo->pop(kWait);
    ASSERT_TRUE(got) << rig.source->statuses().at(0).reason;
    const auto& frame = std::get<sensors::StereoIrFrame>(*got->frame);
    EXPECT_EQ(frame.header.sequence, k - 30);
    EXPECT_EQ(frame.header.device_time_ns, sent.header.device_time_ns / 100 * 100);
    EXPECT_TRUE(frame.left.data == sent.left.data) << "frame " << k;
    EXPECT_TRUE(frame.right.data == sent.right.data) << "frame " << k;
    EXPECT_EQ(frame.left_intrinsics, sent.left_intrinsics);
    EXPECT_EQ(frame.right_intrinsics, sent.right_intrinsics);
    EXPECT_TRUE(nearPose(frame.right_from_left, sent.right_from_left, 1e-4));  // f32 metres on the wire
    const auto a = offline.track(sent), b = live.track(frame);
    ASSERT_EQ(a.targets.size(), b.targets.size());
    for (std::size_t i = 0; i < a.targets.size(); ++i) {
      EXPECT_EQ(a.targets[i].status, b.targets[i].status) << k;
      EXPECT_LT(geometry::translationDistance(a.targets[i].sensor_from_target, b.targets[i].sensor_from_target), 1e-3) << "frame " << k;
      tracked += a.targets[i].status == tracking::ir::TargetStatus::ok;
    }
    const auto pose = poses->pop(kWait);  // the left camera's pose, the headset's without the AHAT
    ASSERT_TRUE(pose);
    const auto& record = std::get<sensors::PoseRecord>(*pose->frame);
    EXPECT_EQ(record.status, "ok");
    EXPECT_EQ(record.header.device_time_ns, frame.header.device_time_ns);
  }
  EXPECT_GT(tracked, 30) << "the femur's target in every frame, the drill's in some";
  const Hl2ssRig r = rig.source->rig();
  ASSERT_TRUE(r.holo_from_stereo_left);
  EXPECT_FALSE(r.holo_from_tof);
  EXPECT_TRUE(nearPose(*r.holo_from_stereo_left, rig.room.publishedCalibration().holo_from_stereo_left, 1e-3));
  const auto statuses = rig.source->statuses();
  ASSERT_EQ(statuses.size(), 2u);
  EXPECT_EQ(statuses[0].name, "vlc left-front");
  EXPECT_EQ(statuses[1].name, "vlc right-front");
  EXPECT_EQ(statuses[1].frames, 30u);
  EXPECT_EQ(rig.source->unpairedVlcFrames(), 0u);
}

// The right camera's frame is lost once: the left one is dropped (counted) when the right camera's next frame shows
// it can no longer pair, and the next pair comes whole. Then a left frame is replaced by the next left frame before
// its partner came: dropped too.
TEST(Hl2ssLive, AFrontFrameWithoutItsPartnerIsDroppedAndTheNextPairComes) {
  VlcRig rig;
  auto stereo = rig.start();
  rig.send(30, {Port::vlc_left_front});
  rig.waitForFrames(0, 1);
  rig.send(31, {Port::vlc_right_front});
  rig.waitForFrames(1, 1);
  // The frame is counted before it is paired: wait for the pairing (the bound is on a hang, not a pace).
  const auto deadline = std::chrono::steady_clock::now() + kWait;
  while (rig.source->unpairedVlcFrames() < 1 && std::chrono::steady_clock::now() < deadline) std::this_thread::yield();
  EXPECT_EQ(rig.source->unpairedVlcFrames(), 1u);
  const sensors::StereoIrFrame sent = rig.send(31, {Port::vlc_left_front});
  const auto got = stereo->pop(kWait);
  ASSERT_TRUE(got) << rig.source->statuses().at(0).reason;
  const auto& frame = std::get<sensors::StereoIrFrame>(*got->frame);
  EXPECT_EQ(frame.header.device_time_ns, sent.header.device_time_ns / 100 * 100);
  EXPECT_TRUE(frame.left.data == sent.left.data);
  EXPECT_TRUE(frame.right.data == sent.right.data);
  rig.send(32, {Port::vlc_left_front});
  rig.waitForFrames(0, 3);
  const sensors::StereoIrFrame next = rig.send(33);
  const auto second = stereo->pop(kWait);
  ASSERT_TRUE(second);
  EXPECT_TRUE(std::get<sensors::StereoIrFrame>(*second->frame).left.data == next.left.data);
  EXPECT_EQ(rig.source->unpairedVlcFrames(), 2u);
}

}  // namespace
}  // namespace hipnav::devices::hl2ss
