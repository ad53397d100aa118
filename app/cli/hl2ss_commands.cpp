// hipnav-cli hl2ss-emulate (a simulated HoloLens 2 on the hl2ss ports) and rec capture (a live source into a
// recording). docs/hl2ss.md.
#include <csignal>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>

#include "base/error.h"
#include "commands.h"
#include "devices/hl2ss/emulator.h"
#include "devices/hl2ss/source.h"
#include "geometry/pose_json.h"
#include "session/recording.h"
#include "sim/scenario.h"
#include "sim/sim_source.h"

namespace hipnav::cli {
namespace {

namespace hl2ss = devices::hl2ss;

constexpr std::uint64_t kFiletimeOfUnixEpoch = 116444736000000000ull;  // 100 ns from 1601 to 1970

std::atomic<bool> interrupted{false};

struct EmulateOptions {
  std::string scenario, bind = "127.0.0.1", out;
  int port_base = hl2ss::kDefaultPortBase;
  double duration = 0;
};

// The device's QPC clock starts at the simulation's t = 0, which is now: the offset makes its ticks today's UTC.
std::uint64_t utcOffsetNow() {
  const auto unix_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
  return static_cast<std::uint64_t>(unix_ns / 100) + kFiletimeOfUnixEpoch;
}

int runEmulate(const EmulateOptions& o) {
  sim::LoadedScenario loaded = sim::loadScenario(o.scenario, resourceDir());
  for (const auto& w : loaded.warnings) std::cerr << "warning: " << w << '\n';
  sim::Scenario& scenario = loaded.scenario;
  if (o.duration > 0) scenario.duration_s = o.duration;
  if (!scenario.tof.enabled || scenario.tof.sensor != "hololens2")
    throw InvalidInput(o.scenario + ": tof: the emulator serves a HoloLens 2's AHAT; the scenario's ToF is " +
                       (scenario.tof.enabled ? "a " + scenario.tof.sensor : std::string("off")) + " (set \"sensor\": \"hololens2\")");
  sim::SimSource source(scenario, {/*realtime=*/true, scenario.duration_s});
  const std::uint64_t utc_offset = utcOffsetNow();
  hl2ss::Emulator emulator({.bind_address = o.bind, .port_base = static_cast<std::uint16_t>(o.port_base), .utc_offset_ticks = utc_offset});
  emulator.addAhat(hl2ss::ahatCalibrationOf(*source.tofUnprojection(), source.calibration().holo_from_tof.inverse()));
  emulator.addVoice();
  emulator.start();
  std::cout << "hl2ss-emulate: " << scenario.name << " as a HoloLens 2 on " << o.bind << ": AHAT on port "
            << emulator.port(hl2ss::Port::ahat) << ", remote configuration on " << emulator.port(hl2ss::Port::remote_configuration)
            << ", voice input on " << emulator.port(hl2ss::Port::voice_input)
            << "; " << scenario.duration_s << " s (Ctrl-C ends it)" << std::endl;
  std::unique_ptr<SimRecorder> recorder;
  if (!o.out.empty()) recorder = std::make_unique<SimRecorder>(source, scenario, o.scenario, o.out, "hipnav-cli hl2ss-emulate");
  interrupted = false;
  std::signal(SIGINT, [](int) { interrupted = true; });
  auto queue = source.subscribeAll(64, sensors::Overflow::block);
  source.start();
  std::uint64_t sent = 0, said = 0;
  while (!interrupted) {
    auto item = queue->pop(std::chrono::milliseconds(200));
    if (!item) {
      if (queue->closed() && queue->size() == 0) break;
      continue;
    }
    if (const auto* tof = std::get_if<sensors::TofFrame>(item->frame.get())) {
      const double t = static_cast<double>(tof->header.device_time_ns) * 1e-9;
      emulator.sendAhat(hl2ss::ahatFrameOf(*tof), static_cast<std::uint64_t>(tof->header.device_time_ns / 100),
                        source.headsetPoseAt(t, tof->header.sequence).dst_from_src);
      ++sent;
    } else if (const auto* event = std::get_if<sensors::EventRecord>(item->frame.get()); event && event->type == "command") {
      // The operator's spoken command, heard when the simulator says it.
      const nlohmann::json j = nlohmann::json::parse(event->json, nullptr, false);
      if (j.is_object() && j.contains("command") && j["command"].is_string()) {
        emulator.say(j["command"].get<std::string>(), utc_offset + static_cast<std::uint64_t>(event->header.device_time_ns / 100));
        ++said;
      }
    }
    if (recorder) recorder->append(*item);
  }
  std::signal(SIGINT, SIG_DFL);
  source.stop();
  emulator.stop();
  if (recorder) recorder->close();
  if (source.state() == sensors::SourceState::failed) throw Error("simulator failed: " + source.failureMessage());
  std::cout << "hl2ss-emulate: " << sent << " AHAT frames served, " << said << " phrases said" << (recorder ? "; " + recorder->summary() + " recorded into " + o.out : "") << '\n';
  return kExitOk;
}

struct CaptureOptions {
  std::string source, out;
  double duration = 10;
};

int runCapture(const CaptureOptions& o) {
  hl2ss::Hl2ssSource source(hl2ss::parseHl2ssSpec(o.source));
  auto queue = source.subscribeAll(256, sensors::Overflow::drop_oldest);
  source.start();
  // The recording opens once the device has given its calibration and clock: the metadata carries them.
  // A stream opens only once the calibration is in.
  source.waitForStatuses([](const auto& all) { return all.at(0).connections > 0; }, 10.0);
  if (!source.holoFromTof()) {
    const auto s = source.statuses().at(0);
    std::cerr << "error: " << o.source << ": no calibration from the headset within 10 s (" << s.status << ": " << s.reason << ")\n";
    return kExitFailure;
  }
  session::RecordingOptions options;
  options.metadata_json = nlohmann::json{{"source", "hipnav-cli rec capture"},
                                         {"device", o.source},
                                         {"utc_offset_ticks", *source.utcOffsetTicks()},
                                         {"calibration", {{"holo_from_tof", geometry::rowMajorJson(*source.holoFromTof())}}}}
                              .dump();
  session::RecordingWriter writer(o.out, options);
  for (const auto& stream : source.streams()) writer.addStream(stream);
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(o.duration);
  std::uint64_t frames = 0;
  interrupted = false;
  std::signal(SIGINT, [](int) { interrupted = true; });
  while (!interrupted && std::chrono::steady_clock::now() < end)
    if (auto item = queue->pop(std::chrono::milliseconds(50))) frames += writer.append(item->stream, *item->frame);
  std::signal(SIGINT, SIG_DFL);
  source.stop();
  writer.close();
  const auto statuses = source.statuses();
  const auto& s = statuses.at(0);
  std::cout << "rec capture: " << frames << " frames from " << o.source << " into " << o.out << " (AHAT " << s.frames << " frames, "
            << s.connections << " connection" << (s.connections == 1 ? "" : "s") << ", " << s.not_located << " not located, "
            << s.bad_packets << " bad packets; status " << s.status << ")";
  if (statuses.size() > 1) std::cout << "; voice commands heard: " << statuses[1].frames << " (" << statuses[1].status << ")";
  std::cout << '\n';
  return kExitOk;
}

}  // namespace

void addHl2ssCommands(CLI::App& app, Action& action) {
  static EmulateOptions emulate;
  CLI::App* e = app.add_subcommand("hl2ss-emulate", "Serve a scenario's HoloLens 2 sensors on the hl2ss ports, as the headset's hl2ss server does");
  e->add_option("SCENARIO", emulate.scenario, "Scenario with a HoloLens 2 ToF (tof.sensor hololens2)")->required();
  e->add_option("--bind", emulate.bind, "IPv4 address to listen on")->capture_default_str();
  e->add_option("--port-base", emulate.port_base, "The first port (hl2ss: 3800); every port moves with it")->capture_default_str()->check(CLI::Range(1, 65535 - 21));
  e->add_option("--out", emulate.out, "Also write the simulator's recording and truth.jsonl of the run here");
  e->add_option("--duration", emulate.duration, "Seconds to serve (default: the scenario's)")->check(CLI::PositiveNumber);
  e->callback([&action] { action = [] { return runEmulate(emulate); }; });

  static CaptureOptions capture;
  CLI::App* rec = app.get_subcommand("rec");
  CLI::App* c = rec->add_subcommand("capture", "Record a live source (hl2ss:HOST[:PORT_BASE]) for a while");
  c->add_option("--source", capture.source, "hl2ss:HOST[:PORT_BASE] (port base 3800 unless given)")->required();
  c->add_option("--duration", capture.duration, "Seconds to record")->capture_default_str()->check(CLI::PositiveNumber);
  c->add_option("--out", capture.out, "Output recording folder (must not hold a recording)")->required();
  c->callback([&action] { action = [] { return runCapture(capture); }; });
}

}  // namespace hipnav::cli
