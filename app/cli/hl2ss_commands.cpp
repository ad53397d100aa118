// hipnav-cli hl2ss-emulate (a simulated HoloLens 2 on the hl2ss ports) and rec capture (a live source into a
// recording). docs/hl2ss.md.
#include <chrono>
#include <csignal>
#include <fstream>
#include <functional>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>

#include "base/error.h"
#include "base/log.h"
#include "commands.h"
#include "devices/openni2/source.h"
#include "devices/hl2ss/emulator.h"
#include "devices/hl2ss/source.h"
#include "geometry/pose_json.h"
#include "session/recording.h"
#include "setup/emulated_headset.h"
#include "sim/scenario.h"
#include "sim/sim_source.h"

namespace hipnav::cli {
namespace {

namespace hl2ss = devices::hl2ss;

std::atomic<bool> interrupted{false};

struct EmulateOptions {
  std::string scenario, bind = "127.0.0.1", out, scene_out;
  int port_base = hl2ss::kDefaultPortBase;
  double duration = 0;
  bool lockstep = false;
};

// --scene-out: the plugin's scene after each applied batch, one JSON line (unity_scene.h), timed from the start.
std::function<void(const hl2ss::UnityScene&)> sceneWriter(const std::string& file) {
  if (file.empty()) return {};
  auto out = std::make_shared<std::ofstream>(file);
  if (!*out) throw FileError(file, "cannot open for writing");
  const auto started = std::chrono::steady_clock::now();
  return [out, started, file](const hl2ss::UnityScene& scene) {
    const double t_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    *out << scene.json(t_s) << '\n' << std::flush;
    if (!*out) log::warning("hl2ss-emulate: --scene-out " + file + ": write failed");
  };
}

std::string banner(const hl2ss::Emulator& emulator, const setup::EmulatedSensors& sensors) {
  std::ostringstream os;
  if (sensors.ahat) os << "AHAT on port " << emulator.port(hl2ss::Port::ahat) << ", ";
  if (sensors.vlc) os << "VLC left-front on " << emulator.port(hl2ss::Port::vlc_left_front) << " and right-front on "
                      << emulator.port(hl2ss::Port::vlc_right_front) << ", ";
  if (sensors.pv) os << "PV on " << emulator.port(hl2ss::Port::pv) << ", ";
  os << "remote configuration on " << emulator.port(hl2ss::Port::remote_configuration) << ", voice input on "
     << emulator.port(hl2ss::Port::voice_input) << ", Unity scene on " << emulator.port(hl2ss::Port::unity_message_queue);
  return os.str();
}

int runEmulate(const EmulateOptions& o) {
  sim::LoadedScenario loaded = sim::loadScenario(o.scenario, resourceDir());
  for (const auto& w : loaded.warnings) std::cerr << "warning: " << w << '\n';
  sim::Scenario& scenario = loaded.scenario;
  if (o.duration > 0) scenario.duration_s = o.duration;
  const setup::EmulatedSensors sensors = setup::emulatedSensors(scenario, o.scenario);
  // Live, a sensor that falls behind loses frames, as a real one does; in lockstep every frame is served, in
  // simulated-time order, never before its time: behind real time when rendering cannot keep up (the frames' own
  // clock does not see it), so a capture is the same on a loaded machine.
  sim::SimSource source(scenario, {.realtime = !o.lockstep, .duration_s = scenario.duration_s, .paced = o.lockstep});
  hl2ss::Emulator emulator({.bind_address = o.bind, .port_base = static_cast<std::uint16_t>(o.port_base)});
  setup::addEmulatedSensors(emulator, source, scenario, sensors);
  emulator.addUnityScene(sceneWriter(o.scene_out));
  emulator.start();
  std::cout << "hl2ss-emulate: " << scenario.name << " as a HoloLens 2 on " << o.bind << ": " << banner(emulator, sensors) << "; "
            << scenario.duration_s << " s from the first client (Ctrl-C ends it)" << std::endl;
  std::unique_ptr<SimRecorder> recorder;
  if (!o.out.empty()) recorder = std::make_unique<SimRecorder>(source, scenario, o.scenario, o.out, "hipnav-cli hl2ss-emulate");
  interrupted = false;
  std::signal(SIGINT, [](int) { interrupted = true; });
  auto queue = source.subscribeAll(64, sensors::Overflow::block);
  // The scenario starts when a workstation is there (the operator waits for it): one started later sees it whole,
  // the operator's first words included. The device's clock starts with it.
  while (!interrupted && !emulator.waitForFirstClient(0.2)) {
  }
  // The device's QPC clock starts with the scenario (t = 0 is now): the offset makes its ticks today's UTC.
  const std::uint64_t utc_offset = hl2ss::filetimeNow();
  emulator.setUtcOffsetTicks(utc_offset);
  source.start();
  setup::EmulatedCounts counts;
  while (!interrupted) {
    auto item = queue->pop(std::chrono::milliseconds(200));
    if (!item) {
      if (queue->closed() && queue->size() == 0) break;
      continue;
    }
    setup::sendEmulatedFrame(emulator, source, utc_offset, item->stream, *item->frame, counts);
    if (recorder) recorder->append(*item);
  }
  std::signal(SIGINT, SIG_DFL);
  source.stop();
  emulator.stop();
  if (recorder) recorder->close();
  if (source.state() == sensors::SourceState::failed) throw Error("simulator failed: " + source.failureMessage());
  std::cout << "hl2ss-emulate: " << counts.ahat << " AHAT frames, " << counts.vlc << " VLC pairs and " << counts.pv << " PV frames served, "
            << counts.said << " phrases said"
            << (recorder ? "; " + recorder->summary() + " recorded into " + o.out : "") << '\n';
  return kExitOk;
}

struct CaptureOptions {
  std::string source, out, camera_calibration;
  int color_jpeg = 0;
  double duration = 10;
  double stall_ms = 200;
};

// "ahat 300 frames, 1 connection, 0 not located, 0 bad packets; status ok"
std::string streamSummary(const hl2ss::Hl2ssStreamStatus& s) {
  std::ostringstream os;
  os << s.name << ' ' << s.frames << " frames, " << s.connections << " connection" << (s.connections == 1 ? "" : "s") << ", "
     << s.not_located << " not located, " << s.bad_packets << " bad packets; status " << s.status;
  return os.str();
}

int runCapture(const CaptureOptions& o) {
  hl2ss::Hl2ssSourceOptions options = hl2ss::parseHl2ssSpec(o.source);
  options.stall_s = o.stall_ms * 1e-3;
  hl2ss::Hl2ssSource source(options);
  auto queue = source.subscribeAll(256, sensors::Overflow::drop_oldest);
  source.start();
  // The recording opens once the device has given its calibration and clock: the metadata carries them. A stream
  // opens only once its calibration is in.
  const std::size_t sensor_streams = (options.ahat ? 1 : 0) + (options.vlc ? 2 : 0) + (options.pv ? 1 : 0);
  source.waitForStatuses([&](const auto& all) {
    for (std::size_t i = 0; i < sensor_streams; ++i)
      if (all[i].connections == 0) return false;
    return true;
  }, 10.0);
  // The PV's placement needs its first frames and the rig's poses around them.
  if (options.pv) source.waitForRig([](const hl2ss::Hl2ssRig& r) { return r.holo_from_pv.has_value(); }, 10.0);
  const hl2ss::Hl2ssRig rig = source.rig();
  if (options.pv && !rig.holo_from_pv) {
    std::cerr << "error: " << o.source << ": the PV camera was not placed on the rig within 10 s (no PV frames with located rig poses around them)\n";
    return kExitFailure;
  }
  if ((options.ahat && !rig.holo_from_tof) || (options.vlc && !rig.holo_from_stereo_left)) {
    for (const auto& s : source.statuses())
      if (s.connections == 0 && s.name != "voice")
        std::cerr << "error: " << o.source << ": no calibration of the " << s.name << " from the headset within 10 s (" << s.status << ": " << s.reason << ")\n";
    return kExitFailure;
  }
  session::RecordingOptions recording;
  recording.color_jpeg_quality = o.color_jpeg;
  recording.metadata_json = nlohmann::json{{"source", "hipnav-cli rec capture"},
                                           {"device", o.source},
                                           {"utc_offset_ticks", *source.utcOffsetTicks()},
                                           {"calibration", nlohmann::json::parse(hl2ss::rigCalibrationJson(rig))}}
                                .dump();
  session::RecordingWriter writer(o.out, recording);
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
  std::cout << "rec capture: " << frames << " frames from " << o.source << " into " << o.out << " (";
  const auto statuses = source.statuses();
  for (std::size_t i = 0; i < sensor_streams; ++i) std::cout << (i ? "; " : "") << streamSummary(statuses[i]);
  std::cout << ")";
  if (options.vlc) std::cout << "; VLC frames without a partner: " << source.unpairedVlcFrames();
  if (statuses.size() > sensor_streams) std::cout << "; voice commands heard: " << statuses.back().frames << " (" << statuses.back().status << ")";
  std::cout << '\n';
  return kExitOk;
}

}  // namespace

void addHl2ssCommands(CLI::App& app, Action& action) {
  static EmulateOptions emulate;
  CLI::App* e = app.add_subcommand("hl2ss-emulate", "Serve a scenario's HoloLens 2 sensors on the hl2ss ports, as the headset's hl2ss server does");
  e->add_option("SCENARIO", emulate.scenario, "Scenario with a HoloLens 2 ToF (tof.sensor hololens2) or front VLC pair (stereo.sensor hololens2)")->required();
  e->add_option("--bind", emulate.bind, "IPv4 address to listen on")->capture_default_str();
  e->add_option("--port-base", emulate.port_base, "The first port (hl2ss: 3800); every port moves with it")->capture_default_str()->check(CLI::Range(1, 65535 - 21));
  e->add_option("--out", emulate.out, "Also write the simulator's recording and truth.jsonl of the run here");
  e->add_option("--scene-out", emulate.scene_out, "Write the Unity scene (port 3816) after every applied command batch, one JSON line each");
  e->add_option("--duration", emulate.duration, "Seconds to serve (default: the scenario's)")->check(CLI::PositiveNumber);
  e->add_flag("--lockstep", emulate.lockstep, "Serve every frame in order, behind real time if rendering cannot keep up (default: frames a slow renderer misses are lost)");
  e->callback([&action] { action = [] { return runEmulate(emulate); }; });

  static CaptureOptions capture;
  CLI::App* rec = app.get_subcommand("rec");
  CLI::App* c = rec->add_subcommand("capture", "Record a live source (a HoloLens 2 through hl2ss, a depth camera through OpenNI2) for a while");
  c->add_option("--source", capture.source, std::string(devices::hl2ss::kHl2ssSpecForm) + " (port base 3800, the AHAT, raw, unless given; profiles raw, h264, h264-base, h264-high, h265), or " +
                                                devices::openni2::kOpenni2SpecForm + " (docs/openni2.md)")->required();
  addColorJpegOption(*c, capture.color_jpeg);
  c->add_option("--camera-calibration", capture.camera_calibration, "OpenNI2: the camera's intrinsics and cam_from_cam_rgb (hipnav-depth-camera-calibration); default: its fields of view");
  c->add_option("--duration", capture.duration, "Seconds to record")->capture_default_str()->check(CLI::PositiveNumber);
  c->add_option("--out", capture.out, "Output recording folder (must not hold a recording)")->required();
  c->add_option("--stall-ms", capture.stall_ms, "A stream without a frame this long is lost and reopened (more for an emulator in lockstep on a loaded machine)")
      ->capture_default_str()->check(CLI::Range(10.0, 60000.0));
  c->callback([&action] {
    if (!devices::openni2::isOpenni2Spec(capture.source) && !capture.camera_calibration.empty())
      throw CLI::ValidationError("rec capture", "--camera-calibration is for a depth camera through OpenNI2");
    action = [] {
      if (devices::openni2::isOpenni2Spec(capture.source))
        return runOpenni2Capture(capture.source, capture.out, capture.duration, capture.stall_ms, capture.camera_calibration, capture.color_jpeg);
      return runCapture(capture);
    };
  });
}

}  // namespace hipnav::cli
