// Time to render one frame of each simulated sensor, against its real-time budget (1 / rate); and our rasteriser
// against Embree ray casting for the same depth image (the baseline it replaced for pinhole cameras).
#include <benchmark/benchmark.h>

#include <thread>

#include "sim/operating_room.h"
#include "sim/rasterizer.h"
#include "sim/raycaster.h"

namespace hipnav::sim {
namespace {

OperatingRoom& room() {
  static OperatingRoom instance([] {
    Scenario s = defaultScenario(std::filesystem::path(HIPNAV_SOURCE_DIR) / "resources");
    s.stereo.enabled = true;
    s.occluders.push_back({});  // a hand passing from 5 s to 8 s
    return s;
  }());
  return instance;
}

template <auto Render>
void renderStream(benchmark::State& state, double rate_hz) {
  std::uint64_t sequence = static_cast<std::uint64_t>(6.5 * rate_hz);  // mid-approach, the hand in view
  for (auto _ : state) benchmark::DoNotOptimize((room().*Render)(sequence++));
  state.counters["budget_ms"] = 1000.0 / rate_hz;
}

void BM_RenderTofHololens1(benchmark::State& state) { renderStream<&OperatingRoom::renderTof>(state, room().tofRateHz()); }
BENCHMARK(BM_RenderTofHololens1)->Unit(benchmark::kMillisecond);

void BM_RenderStereoIr2x640x480(benchmark::State& state) {
  renderStream<&OperatingRoom::renderStereo>(state, room().stereoRateHz());
}
BENCHMARK(BM_RenderStereoIr2x640x480)->Unit(benchmark::kMillisecond);

void BM_RenderDepth640x480(benchmark::State& state) { renderStream<&OperatingRoom::renderDepth>(state, room().depthRateHz()); }
BENCHMARK(BM_RenderDepth640x480)->Unit(benchmark::kMillisecond);

void BM_RenderColor640x480(benchmark::State& state) { renderStream<&OperatingRoom::renderColor>(state, room().colorRateHz()); }
BENCHMARK(BM_RenderColor640x480)->Unit(benchmark::kMillisecond);

void BM_RenderPv960x540(benchmark::State& state) { renderStream<&OperatingRoom::renderPv>(state, room().pvRateHz()); }
BENCHMARK(BM_RenderPv960x540)->Unit(benchmark::kMillisecond);

void BM_RenderRobot(benchmark::State& state) { renderStream<&OperatingRoom::renderRobot>(state, room().robotRateHz()); }
BENCHMARK(BM_RenderRobot)->Unit(benchmark::kMicrosecond);

// The same view for both: the femur 700 mm in front of a 640x480 camera, depth per pixel centre.
struct DepthView {
  model::TriangleMesh femur = model::loadMesh(std::filesystem::path(HIPNAV_SOURCE_DIR) / "resources/models/femur_right_mm.stl");
  sensors::PinholeIntrinsics k{640, 480, 570.3, 570.3, 319.5, 239.5, {}};
  geometry::Rigid3 cam_from_femur = geometry::Rigid3::translation({0, 0, 700}) *
                                    geometry::Rigid3::fromAxisAngle(Eigen::Vector3d(1.2, 0.3, 0)) *
                                    geometry::Rigid3::translation({0, 0, -20});
};

void BM_DepthImageRasterizer(benchmark::State& state) {
  DepthView view;
  Rasterizer raster(view.k);
  std::vector<float> depth(640 * 480);
  for (auto _ : state) {
    raster.clear();
    raster.drawMesh(view.femur, view.cam_from_femur, 1, 1);  // closed and outward-wound: back faces culled
    for (size_t i = 0; i < depth.size(); ++i) depth[i] = raster.samples()[i].inv_z > 0 ? 1 / raster.samples()[i].inv_z : 0;
    benchmark::DoNotOptimize(depth.data());
  }
}
BENCHMARK(BM_DepthImageRasterizer)->Unit(benchmark::kMillisecond);

void BM_DepthImageEmbree(benchmark::State& state) {
  DepthView view;
  Raycaster raycaster;
  raycaster.addMesh(view.femur, view.cam_from_femur);
  std::vector<float> depth(640 * 480);
  const int threads = static_cast<int>(state.range(0));
  auto rows = [&](int first, int end) {
    for (int row = first; row < end; ++row)
      for (int col = 0; col < 640; ++col) {
        const Eigen::Vector3d dir = Eigen::Vector3d((col - view.k.cx) / view.k.fx, (row - view.k.cy) / view.k.fy, 1).normalized();
        const RayHit hit = raycaster.cast(Eigen::Vector3d::Zero(), dir, 3000);
        depth[static_cast<size_t>(row) * 640 + col] = hit.hit ? static_cast<float>(hit.distance_mm * dir.z()) : 0;
      }
  };
  for (auto _ : state) {
    if (threads == 1) {
      rows(0, 480);
    } else {
      std::thread other([&] { rows(240, 480); });
      rows(0, 240);
      other.join();
    }
    benchmark::DoNotOptimize(depth.data());
  }
}
BENCHMARK(BM_DepthImageEmbree)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace hipnav::sim

BENCHMARK_MAIN();
