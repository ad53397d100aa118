// The whole ToF IR pipeline (binarize to pose) per frame, against the same pipeline built on OpenCV's
// SimpleBlobDetector and on connectedComponentsWithStats, and against reading the frame once.
#include <benchmark/benchmark.h>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "model/ir_target.h"
#include "sim/operating_room.h"
#include "tracking/ir/tof_tracker.h"

namespace hipnav::tracking::ir {
namespace {

// Four distinct targets on the femur, with spurious spots: the frames the issue asks for.
struct Bench {
  std::vector<model::IrTargetDefinition> targets;
  sensors::TofFrame frame;
};

Bench makeBench(const std::string& sensor) {
  const std::filesystem::path resources = std::filesystem::path(HIPNAV_SOURCE_DIR) / "resources";
  sim::Scenario s = sim::defaultScenario(resources);
  s.tof.sensor = sensor;
  s.tof.spurious_reflections = 6;
  s.drill.enabled = false;
  const model::IrTargetDefinition femur = model::loadIrTarget(resources / "tools/ir_target_femur.json");
  const model::IrTargetDefinition drill = model::loadIrTarget(resources / "tools/ir_target_drill.json");
  model::IrTargetDefinition mirrored = femur, scaled = drill;
  mirrored.name = "mirrored";
  for (auto& p : mirrored.spheres_mm) p.y() = -p.y() * 1.3;
  scaled.name = "scaled";
  for (auto& p : scaled.spheres_mm) p *= 0.8;
  s.ir_targets.clear();
  const Eigen::Vector3d positions[4] = {{80, -60, -10}, {80, 20, -160}, {80, -40, 40}, {80, 40, -60}};
  const model::IrTargetDefinition* defs[4] = {&femur, &drill, &mirrored, &scaled};
  for (int i = 0; i < 4; ++i) {
    sim::IrTargetPlacement placement;
    placement.definition = *defs[i];
    placement.position_mm = positions[i];
    s.ir_targets.push_back(placement);
    }
  sim::OperatingRoom room(s);
  Bench bench;
  bench.frame = room.renderTof(3);
  for (const auto* d : defs) bench.targets.push_back(*d);
  return bench;
}

const Bench& hl1() {
  static const Bench b = makeBench("hololens1");
  return b;
}
const Bench& hl2() {
  static const Bench b = makeBench("hololens2");
  return b;
}

void BM_TofPipeline(benchmark::State& state, const Bench& (*bench)()) {
  const Bench& b = bench();
  TofTargetTracker tracker(b.targets);
  int ok = 0;
  for (auto _ : state) {
    const IrTrackingResult r = tracker.track(b.frame);
    ok = 0;
    for (const auto& t : r.targets) ok += t.status == TargetStatus::ok;
    benchmark::DoNotOptimize(r);
  }
  state.counters["targets_ok"] = ok;
  if (ok != 4) state.SkipWithError("not all 4 targets tracked: the benchmark would time the lost path");
}
BENCHMARK_CAPTURE(BM_TofPipeline, hololens1_448x450, hl1)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_TofPipeline, hololens2_512x512, hl2)->Unit(benchmark::kMicrosecond);

// The rest of the pipeline after the blobs, shared by the OpenCV variants.
int finish(const Bench& b, const std::vector<Blob>& blobs, TargetFitOptions& fit) {
  std::vector<Eigen::Vector3d> points;
  const ThresholdRange range = defaultThreshold(b.frame.sensor.reflectivity_bits);
  for (const Blob& blob : blobs) {
    const SphereCentre c = sphereCentreFromDepth(b.frame, blob, weightedCentre(b.frame.reflectivity, blob), 5.75, range.low);
    if (c.ok) points.push_back(c.centre_mm);
  }
  int ok = 0;
  for (const auto& t : fitTargets(points, b.targets, fit)) ok += t.status == TargetStatus::ok;
  return ok;
}

// tuned: one threshold at the saturation level (the fastest it can be set up); default: OpenCV's own threshold
// scan (50 to 220 in steps of 10, blobs kept when seen at 2 levels) with only the area limits widened.
void BM_SimpleBlobDetectorPipeline(benchmark::State& state, const Bench& (*bench)(), bool tuned) {
  const Bench& b = bench();
  cv::SimpleBlobDetector::Params params;
  params.filterByColor = true;
  params.blobColor = 255;
  params.minArea = 1;
  params.maxArea = 400;
  if (tuned) {
    params.minThreshold = 249;
    params.maxThreshold = 251;
    params.thresholdStep = 1;
    params.minRepeatability = 1;
    params.filterByCircularity = false;
    params.filterByConvexity = false;
    params.filterByInertia = false;
  }
  const cv::Ptr<cv::SimpleBlobDetector> detector = cv::SimpleBlobDetector::create(params);
  const ThresholdRange range = defaultThreshold(b.frame.sensor.reflectivity_bits);
  const cv::Mat image16(b.frame.reflectivity.height, b.frame.reflectivity.width, CV_16U,
                        const_cast<std::uint16_t*>(b.frame.reflectivity.data.data()));
  TargetFitOptions fit;
  int ok = 0;
  for (auto _ : state) {
    cv::Mat image8;
    image16.convertTo(image8, CV_8U, 250.0 / range.low);
    std::vector<cv::KeyPoint> keypoints;
    detector->detect(image8, keypoints);
    std::vector<Blob> blobs;
    for (const auto& k : keypoints) {
      Blob blob;
      const int r = std::max(1, static_cast<int>(std::lround(k.size / 2)));
      blob.col = k.pt.x;
      blob.row = k.pt.y;
      blob.col_min = std::max(0, static_cast<int>(k.pt.x) - r);
      blob.col_max = std::min(image8.cols - 1, static_cast<int>(k.pt.x) + r);
      blob.row_min = std::max(0, static_cast<int>(k.pt.y) - r);
      blob.row_max = std::min(image8.rows - 1, static_cast<int>(k.pt.y) + r);
      blobs.push_back(blob);
    }
    ok = finish(b, blobs, fit);
  }
  state.counters["targets_ok"] = ok;
}
BENCHMARK_CAPTURE(BM_SimpleBlobDetectorPipeline, tuned_hololens1_448x450, hl1, true)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_SimpleBlobDetectorPipeline, tuned_hololens2_512x512, hl2, true)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_SimpleBlobDetectorPipeline, default_hololens1_448x450, hl1, false)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_SimpleBlobDetectorPipeline, default_hololens2_512x512, hl2, false)->Unit(benchmark::kMicrosecond);

void BM_ConnectedComponentsPipeline(benchmark::State& state, const Bench& (*bench)()) {
  const Bench& b = bench();
  const ThresholdRange range = defaultThreshold(b.frame.sensor.reflectivity_bits);
  const cv::Mat image16(b.frame.reflectivity.height, b.frame.reflectivity.width, CV_16U,
                        const_cast<std::uint16_t*>(b.frame.reflectivity.data.data()));
  const ValidRegion region = validRegion(*b.frame.unprojection);
  const BlobFilter filter = sphereBlobFilter(11.5, 190, 200, 1500);
  TargetFitOptions fit;
  int ok = 0;
  for (auto _ : state) {
    cv::Mat mask, labels, stats, centroids;
    cv::inRange(image16, cv::Scalar(range.low), cv::Scalar(range.high), mask);
    const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
    std::vector<Blob> blobs;
    for (int i = 1; i < n; ++i) {
      Blob blob;
      blob.area = stats.at<int>(i, cv::CC_STAT_AREA);
      blob.col_min = stats.at<int>(i, cv::CC_STAT_LEFT);
      blob.row_min = stats.at<int>(i, cv::CC_STAT_TOP);
      blob.col_max = blob.col_min + stats.at<int>(i, cv::CC_STAT_WIDTH) - 1;
      blob.row_max = blob.row_min + stats.at<int>(i, cv::CC_STAT_HEIGHT) - 1;
      blob.col = centroids.at<double>(i, 0);
      blob.row = centroids.at<double>(i, 1);
      if (blob.area < filter.min_area || blob.area > filter.max_area) continue;
      if (!region.contains(blob.row_min - 1, blob.col_min - 1) || !region.contains(blob.row_max + 1, blob.col_max + 1)) continue;
      blobs.push_back(blob);
    }
    ok = finish(b, blobs, fit);
  }
  state.counters["targets_ok"] = ok;
}
BENCHMARK_CAPTURE(BM_ConnectedComponentsPipeline, hololens1_448x450, hl1)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_ConnectedComponentsPipeline, hololens2_512x512, hl2)->Unit(benchmark::kMicrosecond);

// The floor: reading every reflectivity pixel once (a vectorised maximum, as binarize() skips dark stretches).
void BM_ReadFrameOnce(benchmark::State& state, const Bench& (*bench)()) {
  const Bench& b = bench();
  const auto& data = b.frame.reflectivity.data;
  for (auto _ : state) {
    std::uint16_t peak = 0;
    for (size_t i = 0; i + 32 <= data.size(); i += 32) {
      std::uint16_t chunk = 0;
      for (size_t k = 0; k < 32; ++k) chunk = std::max(chunk, data[i + k]);
      peak = std::max(peak, chunk);
    }
    benchmark::DoNotOptimize(peak);
  }
}
BENCHMARK_CAPTURE(BM_ReadFrameOnce, hololens1_448x450, hl1)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_ReadFrameOnce, hololens2_512x512, hl2)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace hipnav::tracking::ir

BENCHMARK_MAIN();
