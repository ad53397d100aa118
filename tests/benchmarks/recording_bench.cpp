// Recording throughput for the workstation's sensor mix (ToF + depth camera + colour camera), on this machine.
// Real time needs 30 frames/s of each (~70 MB/s raw); the counters say how many times real time the writer keeps.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <random>

#include "session/recording.h"
#include "sim/sim_source.h"
#include "sim/scenario.h"

namespace hipnav::session {
namespace {

using namespace hipnav::sensors;

// Sensor-like content: smooth scenes with noise, so compression sees what it would see live.
struct SensorMix {
  TofFrame tof;
  DepthFrame depth;
  ColorFrame color;

  SensorMix() {
    std::mt19937_64 rng(1);
    std::normal_distribution<double> noise(0, 1);
    const TofSensorModel model = hololens1ShortThrow();
    tof.sensor = model;
    PinholeIntrinsics k{model.width, model.height, 180, 180, model.width / 2.0, model.height / 2.0, {}};
    tof.unprojection = std::make_shared<UnprojectionMap>(pinholeUnprojectionMap(k, 220));
    tof.reflectivity = ImageU16(model.width, model.height);
    tof.depth_mm = ImageU16(model.width, model.height);
    for (int r = 0; r < model.height; ++r)
      for (int c = 0; c < model.width; ++c) {
        tof.reflectivity.at(r, c) = static_cast<std::uint16_t>(std::clamp(30 + 6 * noise(rng), 0.0, 255.0));
        tof.depth_mm.at(r, c) = static_cast<std::uint16_t>(600 + 0.2 * r + 3 * noise(rng));
      }
    depth.intrinsics = {640, 480, 525, 525, 320, 240, {}};
    depth.depth_mm = ImageU16(640, 480);
    for (int r = 0; r < 480; ++r)
      for (int c = 0; c < 640; ++c) depth.depth_mm.at(r, c) = static_cast<std::uint16_t>(700 + 0.5 * r + 2 * noise(rng));
    color.intrinsics = depth.intrinsics;
    color.rgb = ImageU8(640, 480, 3);
    for (int r = 0; r < 480; ++r)
      for (int c = 0; c < 640; ++c)
        for (int ch = 0; ch < 3; ++ch)
          color.rgb.at(r, c, ch) = static_cast<std::uint8_t>(std::clamp(80 + c / 8 + 20 * ch + 3 * noise(rng), 0.0, 255.0));
  }
  size_t rawBytes() const {
    return (tof.reflectivity.data.size() + tof.depth_mm.data.size() + depth.depth_mm.data.size()) * 2 +
           color.rgb.data.size();
  }
};

void BM_RecordSensorMix(benchmark::State& state) {
  SensorMix mix;
  const auto dir = std::filesystem::temp_directory_path() / ("hipnav_bench_" + std::to_string(::getpid()));
  std::uint64_t sets = 0, stored = 0, raw = 0;
  for (auto _ : state) {
    std::filesystem::remove_all(dir);
    RecordingOptions options;
    options.zstd_level = static_cast<int>(state.range(0));
    RecordingWriter writer(dir, options);
    // One second of the three 30 Hz streams, written as fast as the writer takes them.
    for (int i = 0; i < 30; ++i) {
      const std::int64_t t = i * 33'333'333LL;
      mix.tof.header = {static_cast<std::uint64_t>(i), t, t};
      mix.depth.header = mix.tof.header;
      mix.color.header = mix.tof.header;
      writer.append("tof", mix.tof);
      writer.append("depth", mix.depth);
      writer.append("pv", mix.color);
    }
    writer.close();
    const auto stats = writer.statistics();
    stored += stats.stored_bytes;
    raw += stats.raw_bytes;
    sets += 30;
  }
  std::filesystem::remove_all(dir);
  state.SetBytesProcessed(static_cast<std::int64_t>(raw));
  state.SetItemsProcessed(static_cast<std::int64_t>(sets * 3));  // frames
  state.counters["x_realtime"] = benchmark::Counter(static_cast<double>(sets) / 30.0, benchmark::Counter::kIsRate);
  state.counters["compression"] = static_cast<double>(raw) / static_cast<double>(std::max<std::uint64_t>(stored, 1));
}
BENCHMARK(BM_RecordSensorMix)->Arg(1)->Arg(3)->Unit(benchmark::kMillisecond)->UseRealTime();

// One second of the seed's full stream set, rendered by the simulator: the headset's ToF (HoloLens 1 short throw
// 448x450 at 30 Hz, or HoloLens 2 AHAT 512x512 at 45 Hz) and PV camera (960x540, 30 Hz) and poses, the robot-held
// depth camera (640x480, 30 Hz) and its colour camera (640x480, 30 Hz), the robot's state. The same frames for
// every coding.
std::vector<sensors::StreamFrame> renderSeedSecond(const std::string& headset) {
  sim::Scenario scenario = sim::defaultScenario(std::filesystem::path(HIPNAV_SOURCE_DIR) / "resources");
  scenario.tof.sensor = headset;
  scenario.stereo.enabled = false;
  scenario.color_camera.rate_hz = 30;
  scenario.duration_s = 1.0;
  sim::SimSource source(scenario, {/*realtime=*/false, 1.0});
  auto queue = source.subscribeAll(16, sensors::Overflow::block);
  source.start();
  std::vector<sensors::StreamFrame> all;
  while (auto item = queue->pop(std::chrono::seconds(60))) all.push_back(std::move(*item));
  source.stop();
  return all;
}
const std::vector<sensors::StreamFrame>& seedSecond(bool hololens2) {
  static const std::vector<sensors::StreamFrame> hl1 = renderSeedSecond("hololens1"), hl2 = renderSeedSecond("hololens2");
  return hololens2 ? hl2 : hl1;
}

// Args: coding (0 = format version 1's storage, raw images; 1 = depth and ToF as row deltas, lossless, the default;
// 2 and 3 = deltas and colour as JPEG at quality 90 and 80), headset (1: HoloLens 1 ToF; 2: HoloLens 2 AHAT).
void BM_RecordSeedStreams(benchmark::State& state) {
  const auto& frames = seedSecond(state.range(1) == 2);
  const auto dir = std::filesystem::temp_directory_path() / ("hipnav_bench_seed_" + std::to_string(::getpid()));
  std::uint64_t seconds = 0, stored = 0;
  for (auto _ : state) {
    std::filesystem::remove_all(dir);
    RecordingOptions options;
    options.depth_delta = state.range(0) >= 1;
    options.color_jpeg_quality = state.range(0) == 2 ? 90 : state.range(0) == 3 ? 80 : 0;
    RecordingWriter writer(dir, options);
    for (const auto& item : frames) writer.append(item.stream, *item.frame);
    writer.close();
    stored += writer.statistics().stored_bytes;
    ++seconds;
  }
  std::filesystem::remove_all(dir);
  state.SetItemsProcessed(static_cast<std::int64_t>(seconds * frames.size()));
  state.counters["x_realtime"] = benchmark::Counter(static_cast<double>(seconds), benchmark::Counter::kIsRate);
  state.counters["MB_per_s_of_data"] = static_cast<double>(stored) / static_cast<double>(seconds) / 1e6;
  state.counters["frames_per_s_of_data"] = static_cast<double>(frames.size());
}
BENCHMARK(BM_RecordSeedStreams)->ArgsProduct({{0, 1, 2, 3}, {1, 2}})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace hipnav::session

BENCHMARK_MAIN();
