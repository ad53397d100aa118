// The markerless tracking step on 640x480 simulated depth of the real femur (ROI crop + downsample + table removal
// + point-to-plane ICP, warm-started from the previous frame's pose), against pcl::IterativeClosestPoint set up for
// the same job (same points, same model surface, same guess, its k-d tree built once). Counters: the target
// registration error at the plan's entry (mm) against the simulator's truth. And the global registration (no
// initial pose) on femur poses turned up to 45 deg: mean and slowest time.
#include <benchmark/benchmark.h>
#include <pcl/point_types.h>
#include <pcl/registration/icp.h>

#include <Eigen/Geometry>
#include <random>

#include "plan/femur_anatomy.h"
#include "plan/plan.h"
#include "registration/femur_tracker.h"
#include "sim/operating_room.h"
#include "sim/scenario.h"

namespace {

using namespace hipnav;
using namespace hipnav::registration;

const std::filesystem::path kSource = HIPNAV_SOURCE_DIR;
const RoiSphere kRoi{{0, 0, 700}, 70};

struct Fixture {
  plan::LoadedPlan plan = plan::loadPlan(kSource / "plans/demo.plan.json");
  std::shared_ptr<const FemurModel> model;
  std::vector<sensors::DepthFrame> frames;
  std::vector<geometry::Rigid3> truth;     // cam_from_femur per frame
  std::vector<geometry::Rigid3> tracked;   // the tracker's pose per frame (the warm start of the next)
  Plane table;
  Fixture() {
    plan::AnatomyOptions a;
    a.side = plan.plan.side;
    FemurModelOptions o;
    o.region = {plan::analyzeFemur(*plan.model, a).head.centre_mm, 100};
    model = FemurModel::prepare(*plan.model, o);
    sim::Scenario s = sim::loadScenario(kSource / "resources/scenarios/register-depth.json", kSource / "resources").scenario;
    sim::OperatingRoom room(s);
    FemurTracker tracker(model, kRoi);
    for (std::uint64_t k = 0; k < 31; ++k) {
      frames.push_back(room.renderDepth(k));
      const sim::Truth t = room.truth(double(k) / s.depth_camera.rate_hz);
      truth.push_back(t.world_from_cam.inverse() * t.world_from_femur);
      const TrackingResult r = tracker.update(frames.back());
      tracked.push_back(r.pose_valid ? r.cam_from_femur : truth.back());
    }
    const GlobalResult g = registerGlobally(cropToRoi(frames[0], kRoi, 2), *model);
    table = g.table.value_or(Plane{});
  }
  double tre(const geometry::Rigid3& estimate, std::size_t k) const {
    return (estimate * plan.plan.entry_mm - truth[k] * plan.plan.entry_mm).norm();
  }
};

const Fixture& fixture() {
  static const Fixture f;
  return f;
}

void BM_TrackingStep(benchmark::State& state) {
  const Fixture& f = fixture();
  std::size_t k = 1;
  double tre_sum = 0;
  int n = 0;
  for (auto _ : state) {
    const auto points = withoutPlane(cropToRoi(f.frames[k], kRoi, 2), f.table, 4.0);
    const IcpResult r = alignSurface(points, f.model->surface(), f.tracked[k - 1], warmStartIcp());
    benchmark::DoNotOptimize(r);
    state.PauseTiming();
    tre_sum += f.tre(r.cam_from_femur, k);
    ++n;
    k = k % (f.frames.size() - 1) + 1;
    state.ResumeTiming();
  }
  state.counters["tre_mm"] = tre_sum / n;
}
BENCHMARK(BM_TrackingStep)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

void BM_PclIcpStep(benchmark::State& state) {
  const Fixture& f = fixture();
  pcl::PointCloud<pcl::PointXYZ>::Ptr target(new pcl::PointCloud<pcl::PointXYZ>);
  for (const auto& p : f.model->surface().points) target->push_back({p.x(), p.y(), p.z()});
  pcl::IterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> icp;
  icp.setInputTarget(target);  // its k-d tree, built once
  icp.setMaxCorrespondenceDistance(5.0);
  icp.setMaximumIterations(30);
  icp.setTransformationEpsilon(1e-8);
  icp.setEuclideanFitnessEpsilon(1e-6);
  std::size_t k = 1;
  double tre_sum = 0;
  int n = 0;
  for (auto _ : state) {
    const auto points = withoutPlane(cropToRoi(f.frames[k], kRoi, 2), f.table, 4.0);
    pcl::PointCloud<pcl::PointXYZ>::Ptr source(new pcl::PointCloud<pcl::PointXYZ>);
    for (const auto& p : points) source->push_back({p.x(), p.y(), p.z()});
    icp.setInputSource(source);
    pcl::PointCloud<pcl::PointXYZ> aligned;
    icp.align(aligned, f.tracked[k - 1].inverse().matrix().cast<float>());  // femur_from_cam: the scene onto the model
    benchmark::DoNotOptimize(aligned);
    state.PauseTiming();
    const geometry::Rigid3 femur_from_cam = geometry::Rigid3::fromMatrix(icp.getFinalTransformation().cast<double>(), 1e-3);
    tre_sum += f.tre(femur_from_cam.inverse(), k);
    ++n;
    k = k % (f.frames.size() - 1) + 1;
    state.ResumeTiming();
  }
  state.counters["tre_mm"] = tre_sum / n;
}
BENCHMARK(BM_PclIcpStep)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

// Global registration on 20 femur poses turned up to 45 deg about the head (as in tracker_test.cpp).
void BM_GlobalRegistration(benchmark::State& state) {
  const Fixture& f = fixture();
  static const std::vector<std::vector<Eigen::Vector3f>> scenes = [] {
    sim::Scenario s = sim::loadScenario(kSource / "resources/scenarios/register-depth.json", kSource / "resources").scenario;
    const geometry::Rigid3 world_from_femur0 = sim::OperatingRoom(s).truth(0).world_from_femur;
    s.motion.kind = sim::MotionSpec::Kind::keyframes;
    s.motion.keyframes = {{0.0, world_from_femur0}};
    std::mt19937_64 rng(21);
    std::normal_distribution<double> n(0, 1);
    std::uniform_real_distribution<double> turn(0, 45 * 3.14159265358979323846 / 180), shift(-15, 15);
    const Eigen::Vector3d head = sim::OperatingRoom::femoralHeadInFemur();
    for (int k = 1; k <= 20; ++k) {
      const Eigen::Vector3d axis = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
      s.motion.keyframes.push_back({double(k), world_from_femur0 * geometry::Rigid3::translation(head + Eigen::Vector3d(shift(rng), shift(rng), shift(rng))) *
                                                   geometry::Rigid3::fromAxisAngle(turn(rng) * axis) * geometry::Rigid3::translation(-head)});
    }
    s.duration_s = 21;
    s.depth_camera.rate_hz = 1;
    sim::OperatingRoom room(s);
    std::vector<std::vector<Eigen::Vector3f>> out;
    for (std::uint64_t k = 1; k <= 20; ++k) out.push_back(cropToRoi(room.renderDepth(k), kRoi, 2));
    return out;
  }();
  std::size_t k = 0;
  double slowest = 0;
  int found = 0, n = 0;
  for (auto _ : state) {
    const GlobalResult g = registerGlobally(scenes[k], *f.model);
    slowest = std::max(slowest, g.time_ms);
    found += g.success;
    ++n;
    k = (k + 1) % scenes.size();
  }
  state.counters["slowest_ms"] = slowest;
  state.counters["success"] = double(found) / n;
}
BENCHMARK(BM_GlobalRegistration)->Unit(benchmark::kMillisecond)->Iterations(20);

}  // namespace

BENCHMARK_MAIN();
