// The HoloLens 2 loop on loopback, end to end: the emulator sends the simulator's AHAT frame (45 Hz, its pose with
// it), the client receives and decodes it (Hl2ssSource), the IR tracker tracks the targets, the update places the
// arrow on the femur's target, the HologramSink sends its display list, and the emulated plugin applies it. Latency
// is from the emulator's sendAhat() (the sensor's frame leaving the headset) to that batch applied in the scene (the
// arrow's command on the socket, read and applied), steady clock, every frame; the frames are rendered beforehand
// (the headset's rendering is not the workstation's). Arg 0: the AHAT raw; 1: H.264 (the emulator's libx264 encode
// and the client's decode included). publish_*: what HologramSink::publish() costs the tracking loop, against the
// OpenIGTLink Server::publish() of the same updates in the same loop (the baseline). All ms; iterations = frames.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include "devices/hl2ss/emulator.h"
#include "devices/hl2ss/hologram_sink.h"
#include "devices/hl2ss/source.h"
#include "sim/operating_room.h"
#include "sim/scenario.h"
#include "streaming/server.h"
#include "tracking/ir/tof_tracker.h"

namespace {

using namespace hipnav;
using namespace hipnav::devices::hl2ss;
using Clock = std::chrono::steady_clock;

constexpr int kFrames = 270;  // 6 s at 45 Hz

double ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }
double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))];
}

void BM_AhatToHeadsetScene(benchmark::State& state) {
  const sim::Scenario scenario =
      sim::loadScenario(std::filesystem::path(HIPNAV_SOURCE_DIR) / "resources/scenarios/pv-calibration.json",
                        std::filesystem::path(HIPNAV_SOURCE_DIR) / "resources").scenario;
  sim::OperatingRoom room(scenario);
  std::vector<sensors::TofFrame> frames;
  std::vector<geometry::Rigid3> poses;
  for (int k = 0; k < kFrames; ++k) {
    frames.push_back(room.renderTof(static_cast<std::uint64_t>(k)));
    poses.push_back(room.headsetPoseAt(static_cast<double>(frames.back().header.device_time_ns) * 1e-9, static_cast<std::uint64_t>(k)).dst_from_src);
  }
  Emulator emulator(EmulatorOptions{.port_base = 0, .utc_offset_ticks = 133'000'000'000'000'000ull});  // late 2022
  emulator.addAhat(ahatCalibrationOf(*frames[0].unprojection, room.publishedCalibration().holo_from_tof.inverse()));
  emulator.addUnityScene();
  emulator.start();
  Hl2ssSourceOptions o;
  o.ports = {{Port::ahat, emulator.port(Port::ahat)}, {Port::remote_configuration, emulator.port(Port::remote_configuration)}};
  o.voice = false;
  o.ahat_profile = state.range(0) ? VideoProfile::h264_main : VideoProfile::raw;
  Hl2ssSource source(o);
  auto tof = source.subscribe("tof", 64, sensors::Overflow::drop_oldest);
  source.start();
  HologramSinkOptions sink_options;
  sink_options.port = emulator.port(Port::unity_message_queue);
  HologramSink sink(sink_options);
  sink.start();
  streaming::ServerOptions server_options;
  server_options.port = 0;
  streaming::Server server(server_options);
  if (!emulator.waitForAccepted(Port::ahat, 1, 10) || !emulator.waitForUnityBatches(1, 10)) {
    state.SkipWithError("the client or the sink did not connect");
    return;
  }
  // The workstation: track each frame, place the arrow on the first target tracked, publish to both.
  std::vector<model::IrTargetDefinition> targets;
  for (const auto& t : scenario.ir_targets) targets.push_back(t.definition);
  tracking::ir::TofTrackerOptions tracker_options;
  tracker_options.max_depth_step_mm = 4;  // the H.264 arm measures the path, not the tracker's refusal
  tracking::ir::TofTargetTracker tracker(targets, tracker_options);
  std::vector<double> sink_publish_ms, server_publish_ms;
  std::atomic<bool> stop{false};
  std::jthread workstation([&] {
    while (!stop) {
      auto item = tof->pop(std::chrono::milliseconds(50));
      if (!item) continue;
      const auto& frame = std::get<sensors::TofFrame>(*item->frame);
      const tracking::ir::IrTrackingResult r = tracker.track(frame);
      streaming::StreamUpdate u;
      u.timestamp_s = static_cast<double>(frame.header.device_time_ns) * 1e-9;
      u.anchor_from_arrow = r.targets.front().sensor_from_target;
      u.head = u.shaft = r.targets.front().status == tracking::ir::TargetStatus::ok ? streaming::ArrowState::green : streaming::ArrowState::not_tracked;
      u.stage = 6;
      u.stage_name = "navigate";
      const auto a = Clock::now();
      sink.publish(u);
      const auto b = Clock::now();
      server.publish(u);
      const auto c = Clock::now();
      sink_publish_ms.push_back(ms(b - a));
      server_publish_ms.push_back(ms(c - b));
    }
  });
  std::vector<double> latency_ms;
  std::size_t batches = 1, k = 0, late = 0;
  auto next = Clock::now();
  for (auto _ : state) {
    const auto sent = Clock::now();
    emulator.sendAhat(ahatFrameOf(frames[k]), static_cast<std::uint64_t>(frames[k].header.device_time_ns / 100), poses[k]);
    if (!emulator.waitForUnityBatches(++batches, 1.0)) {  // no batch within 1 s: counted, the run goes on
      ++late;
      batches = batches - 1;
    } else {
      latency_ms.push_back(ms(Clock::now() - sent));
      state.SetIterationTime(latency_ms.back() * 1e-3);
    }
    k = (k + 1) % frames.size();
    next += std::chrono::microseconds(22222);  // 45 Hz
    std::this_thread::sleep_until(next);
  }
  stop = true;
  workstation.join();
  state.counters["published"] = static_cast<double>(sink_publish_ms.size());
  state.counters["source_frames"] = static_cast<double>(source.statuses().at(0).frames);
  if (source.statuses().at(0).status != "ok" || sink.status().status != "ok")
    state.SetLabel("ahat " + source.statuses().at(0).status + " (" + source.statuses().at(0).reason + "), sink " + sink.status().status + " (" + sink.status().reason + ")");
  state.counters["p50_ms"] = percentile(latency_ms, 0.5);
  state.counters["p99_ms"] = percentile(latency_ms, 0.99);
  state.counters["max_ms"] = percentile(latency_ms, 1.0);
  state.counters["no_batch"] = static_cast<double>(late);
  state.counters["sink_publish_p99_ms"] = percentile(sink_publish_ms, 0.99);
  state.counters["igtl_publish_p99_ms"] = percentile(server_publish_ms, 0.99);
}
BENCHMARK(BM_AhatToHeadsetScene)->Arg(0)->Arg(1)->Iterations(kFrames)->UseManualTime()->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
