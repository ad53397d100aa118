// Capture from a depth camera through OpenNI2 while the markerless tracking runs, on this machine: the simulator's
// camera (depth 640x480 + colour 640x480 at 30 Hz, real-time pace, rendered by the plugin on its own threads: more
// load than a real camera, whose frames cost the host nothing) read by Openni2Source, every frame into a recording
// (deltas for depth, colour raw or JPEG 90), the depth frames tracked by FemurTracker, for 20 s of wall time per
// iteration. Counters: the frames lost (by the camera, a frame period late; by the recorder's queue), per cent of
// the frames due, and the tracking's rate. Target: < 0.1 % lost.
#include <benchmark/benchmark.h>

#include <atomic>
#include <fstream>
#include <filesystem>
#include <thread>

#include "devices/openni2/source.h"
#include "model/mesh.h"
#include "plan/plan.h"
#include "registration/femur_tracker.h"
#include "session/recording.h"
#include "setup/live_setup.h"

namespace hipnav {
namespace {

void BM_CaptureWhileTracking(benchmark::State& state) {
  const std::filesystem::path source_dir = HIPNAV_SOURCE_DIR;
  const plan::LoadedPlan loaded = plan::loadPlan(source_dir / "plans/demo.plan.json");
  const auto model = setup::prepareFemurForDepth(*loaded.model, loaded.plan.side, 70, {});
  const double seconds = 20;
  double lost_percent = 0, tracked_hz = 0, frames_due = 0, camera_lost = 0, queue_lost = 0;
  for (auto _ : state) {
    const auto dir = std::filesystem::temp_directory_path() / ("hipnav_bench_capture_" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir);
    // register-depth with its colour camera on, at the seed's 30 Hz, as a file the camera's URI names.
    const auto scenario = dir.string() + ".json";
    {
      std::ofstream(scenario) << R"({"version": 1, "name": "capture", "seed": 3, "duration_s": 600,
        "motion": {"preset": "gentle", "amplitude_mm": 5.0, "period_s": 6.0}, "tof": {"enabled": false},
        "stereo": {"enabled": false}, "pv_camera": {"enabled": false}, "drill": {"enabled": false},
        "depth_camera": {"distance_mm": 700, "rate_hz": 30}, "color_camera": {"rate_hz": 30}})";
    }
    devices::openni2::Openni2SourceOptions options;
    options.uri = std::string("hipnav-sim://") + scenario + "?resources=" + (source_dir / "resources").string();
    devices::openni2::Openni2Source source(options);
    session::RecordingOptions recording;
    recording.color_jpeg_quality = static_cast<int>(state.range(0));
    session::RecordingWriter writer(dir, recording);
    for (const auto& s : source.streams()) writer.addStream(s);
    auto all = source.subscribeAll(256, sensors::Overflow::drop_oldest);
    auto depth = source.subscribe("depth", 2, sensors::Overflow::drop_oldest);
    registration::TrackerOptions tracker_options;
    registration::FemurTracker tracker(model, {{0, 0, 700}, 70}, tracker_options);
    std::atomic<bool> stop{false};
    std::atomic<std::uint64_t> tracked{0};
    source.start();
    std::thread tracking([&] {
      while (!stop)
        if (auto item = depth->pop(std::chrono::milliseconds(50))) {
          tracker.update(std::get<sensors::DepthFrame>(*item->frame));
          ++tracked;
        }
    });
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < end)
      if (auto item = all->pop(std::chrono::milliseconds(50))) writer.append(item->stream, *item->frame);
    stop = true;
    tracking.join();
    source.stop();
    writer.close();
    std::uint64_t got = 0, lost = 0;
    camera_lost = queue_lost = 0;
    for (const auto& s : source.statuses()) {
      const auto queue = source.statistics(s.name.substr(s.name.find(' ') + 1)).dropped;
      got += s.frames;
      lost += s.dropped + queue;
      camera_lost += double(s.dropped);
      queue_lost += double(queue);
    }
    frames_due = double(got + lost);
    lost_percent = 100.0 * double(lost) / frames_due;
    tracked_hz = double(tracked) / seconds;
    std::filesystem::remove_all(dir);
    std::filesystem::remove(scenario);
  }
  state.counters["frames_due"] = frames_due;
  state.counters["camera_lost"] = camera_lost;
  state.counters["queue_lost"] = queue_lost;
  state.counters["lost_percent"] = lost_percent;
  state.counters["tracked_hz"] = tracked_hz;
}
BENCHMARK(BM_CaptureWhileTracking)->Arg(0)->Arg(90)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

}  // namespace
}  // namespace hipnav

BENCHMARK_MAIN();
