// SimSource: the render loop, paced by the wall clock.
#include "sim/sim_source.h"

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <thread>

#include "base/error.h"

namespace hipnav::sim {

SimSource::SimSource(Scenario scenario, SimSourceOptions options) : room_(std::move(scenario)), options_(options) {}

SimSource::~SimSource() { stopAndJoin(); }

std::vector<SimSource::SimStream> SimSource::simStreams() const {
  const Scenario& s = room_.scenario();
  using K = sensors::StreamKind;
  std::vector<SimStream> list;
  auto add = [&](bool enabled, const char* name, K kind, double rate, sensors::Frame (OperatingRoom::*render)(std::uint64_t)) {
    if (enabled) list.push_back({name, kind, rate, render});
  };
  // Wrappers give every renderer the same signature.
  add(s.tof.enabled, "tof", K::tof, room_.tofRateHz(), &OperatingRoom::renderFrame<&OperatingRoom::renderTof>);
  add(s.stereo.enabled, "stereo_ir", K::stereo_ir, room_.stereoRateHz(), &OperatingRoom::renderFrame<&OperatingRoom::renderStereo>);
  add(s.depth_camera.enabled, "depth", K::depth, room_.depthRateHz(), &OperatingRoom::renderFrame<&OperatingRoom::renderDepth>);
  add(s.color_camera.enabled, "color", K::color, room_.colorRateHz(), &OperatingRoom::renderFrame<&OperatingRoom::renderColor>);
  add(s.pv_camera.enabled, "pv", K::color, room_.pvRateHz(), &OperatingRoom::renderFrame<&OperatingRoom::renderPv>);
  add(s.headset.pose_rate_hz > 0, "headset", K::pose, room_.headsetRateHz(),
      &OperatingRoom::renderFrame<&OperatingRoom::renderHeadset>);
  add(s.robot.enabled, "robot", K::robot, room_.robotRateHz(), &OperatingRoom::renderFrame<&OperatingRoom::renderRobot>);
  add(s.digitizer.enabled, "digitizer", K::digitizer, room_.digitizerRateHz(),
      &OperatingRoom::renderFrame<&OperatingRoom::renderDigitizer>);
  // The operator's voice commands: the drill's calibration, then "touch" while the tip rests on each fiducial.
  if (const auto commands = room_.voiceCommands(); !commands.empty()) {
    SimStream voice{"voice", K::event, 1.0 / (s.drill.touch_dwell_s + s.drill.touch_move_s),
                    &OperatingRoom::renderFrame<&OperatingRoom::renderVoice>};
    for (const auto& c : commands) voice.times.push_back(c.time_s);
    voice.count = voice.times.size();
    list.push_back(std::move(voice));
  }
  return list;
}

std::vector<sensors::StreamInfo> SimSource::streams() const {
  std::vector<sensors::StreamInfo> list;
  for (const auto& s : simStreams()) list.push_back({s.name, s.kind, s.rate_hz});
  return list;
}

double SimSource::frameTime(const std::string& stream, std::uint64_t sequence) const {
  for (const auto& s : simStreams())
    if (s.name == stream) return s.time(sequence);
  throw InvalidInput("the simulator has no stream '" + stream + "'");
}

namespace {

std::int64_t hostNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// Sleeps until `due_s` after `start` on the steady clock; false when asked to stop meanwhile.
bool sleepUntilDue(std::chrono::steady_clock::time_point start, double due_s, std::stop_token stop) {
  std::mutex mutex;
  std::condition_variable_any sleeper;
  std::unique_lock lock(mutex);
  const auto wake = start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(due_s));
  return !sleeper.wait_until(lock, stop, wake, [] { return false; }) && !stop.stop_requested();
}

}  // namespace

void SimSource::run(std::stop_token stop) {
  const double duration = options_.duration_s > 0 ? options_.duration_s : room_.scenario().duration_s;
  const std::vector<SimStream> streams = simStreams();
  if (!options_.realtime) {
    // Offline: one thread, every frame in simulated-time order, host time = simulated time.
    const auto start = std::chrono::steady_clock::now();
    std::vector<std::uint64_t> sequence(streams.size(), 0);
    for (std::uint64_t published = 0; !stop.stop_requested(); ++published) {
      size_t next = streams.size();
      double due = INFINITY;
      for (size_t i = 0; i < streams.size(); ++i) {
        if (sequence[i] >= streams[i].count) continue;
        const double t = streams[i].time(sequence[i]);
        if (t < due) {
          due = t;
          next = i;
        }
      }
      if (next == streams.size() || due >= duration) return;
      if (gate_ && !gate_(published, stop)) return;
      if (options_.paced && !sleepUntilDue(start, due, stop)) return;
      publish(streams[next].name, std::make_shared<sensors::Frame>((room_.*(streams[next].render))(sequence[next]++)));
    }
    return;
  }
  // Live: each stream on its own thread, paced by the wall clock like a separate device, so a slow renderer
  // (the colour cameras) never starves the others and both cores are used. The renderers share only const state,
  // except the raycaster, which the ToF alone uses.
  const auto start = std::chrono::steady_clock::now();
  std::mutex failure_mutex;
  std::exception_ptr failure;
  std::atomic<bool> failed{false};
  auto pace = [&](const SimStream& stream) {
    try {
      for (std::uint64_t sequence = 0; sequence < stream.count && !stop.stop_requested() && !failed; ++sequence) {
        const double due = stream.time(sequence);
        if (due >= duration) return;
        const double late = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() - due;
        if (stream.kind != sensors::StreamKind::event && late > 1.0 / stream.rate_hz) {  // a frame period behind: lost, like a real sensor's (a spoken command is not)
          ++skipped_;
          continue;
        }
        if (!sleepUntilDue(start, due, stop)) return;
        auto frame = std::make_shared<sensors::Frame>((room_.*(stream.render))(sequence));
        sensors::headerOf(*frame).host_time_ns = hostNowNs();
        publish(stream.name, std::move(frame));
      }
    } catch (...) {
      std::lock_guard lock(failure_mutex);
      if (!failure) failure = std::current_exception();
      failed = true;
    }
  };
  {
    std::vector<std::jthread> threads;
    for (const auto& stream : streams) threads.emplace_back([&pace, &stream] { pace(stream); });
  }  // joined here
  if (failure) std::rethrow_exception(failure);
}

}  // namespace hipnav::sim
