// The markerless tracking step on 640x480 simulated depth of the real femur (ROI crop + downsample + table removal
// + point-to-plane ICP, warm-started from the previous frame's pose), against the libraries' ICPs set up for the
// same job: the same scene points, the same model points and normals, the same guess, the same correspondence
// distance and stopping rule, each library's k-d tree of the model built once (and Open3D's one-call API as shipped,
// its tree built per call), all on one thread: pcl::IterativeClosestPointWithNormals (point-to-plane),
// pcl::IterativeClosestPoint (point-to-point), Open3D's point-to-plane estimation. Counters: the target
// registration error at the plan's entry (mm) against the simulator's truth and the mean iterations per step. And
// the global registration (no initial pose) on 100 femur poses within 45 deg and in uniformly random orientations:
// time per pose (mean, median, slowest), success and wrong poses accepted.
#include <benchmark/benchmark.h>
#include <pcl/point_types.h>
#include <pcl/registration/icp.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>
#include <type_traits>

#include "open3d_icp.h"
#include "plan/femur_anatomy.h"
#include "plan/plan.h"
#include "core/registration/random_poses.h"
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

// One tracking step per iteration over the 30 frames, each warm-started from our tracker's pose of the frame before
// (the same guess for every method). Counters: the mean TRE at the entry (mm) and the mean iterations per step.
struct StepResult {
  geometry::Rigid3 cam_from_femur;
  int iterations = 0;
};
template <class Align>
void runTrackingSteps(benchmark::State& state, Align&& align) {
  const Fixture& f = fixture();
  std::size_t k = 1;
  double tre_sum = 0, iteration_sum = 0;
  int n = 0;
  for (auto _ : state) {
    const auto points = withoutPlane(cropToRoi(f.frames[k], kRoi, 2), f.table, 4.0);
    const StepResult r = align(points, f.tracked[k - 1]);
    benchmark::DoNotOptimize(r);
    state.PauseTiming();
    tre_sum += f.tre(r.cam_from_femur, k);
    iteration_sum += r.iterations;
    ++n;
    k = k % (f.frames.size() - 1) + 1;
    state.ResumeTiming();
  }
  state.counters["tre_mm"] = tre_sum / n;
  state.counters["iterations"] = iteration_sum / n;
}

// The stopping rule every method below shares: at most 30 iterations, converged when the pose increment is under
// 1e-3 mm and 1e-5 rad; correspondences within 5 mm (ours in production then shrinks it to 3 x RMS, >= 3 mm).
const bench::BaselineStoppingRule kRule;

void BM_TrackingStep(benchmark::State& state) {
  runTrackingSteps(state, [](const std::vector<Eigen::Vector3f>& points, const geometry::Rigid3& guess) {
    const IcpResult r = alignSurface(points, fixture().model->surface(), guess, warmStartIcp());
    return StepResult{r.cam_from_femur, r.iterations};
  });
}
BENCHMARK(BM_TrackingStep)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

// Ours with the baselines' fixed 5 mm correspondence distance.
void BM_TrackingStepFixedDistance(benchmark::State& state) {
  IcpOptions o = warmStartIcp();
  o.max_correspondence_mm = o.min_correspondence_mm = kRule.max_correspondence_mm;
  runTrackingSteps(state, [&o](const std::vector<Eigen::Vector3f>& points, const geometry::Rigid3& guess) {
    const IcpResult r = alignSurface(points, fixture().model->surface(), guess, o);
    return StepResult{r.cam_from_femur, r.iterations};
  });
}
BENCHMARK(BM_TrackingStepFixedDistance)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

// PCL's ICP exposes its iteration count only to subclasses.
template <class Icp>
struct CountingIcp : Icp {
  int iterations() const { return this->nr_iterations_; }
};

// pcl::IterativeClosestPoint* set to the shared rule: its k-d tree of the model built once; the increment's squared
// translation and rotation cosine as its transformation epsilons; its MSE rules (ours has none) off.
template <class Point, class Icp>
void runPclTrackingSteps(benchmark::State& state, Icp& icp) {
  const SurfaceModel& surface = fixture().model->surface();
  typename pcl::PointCloud<Point>::Ptr target(new pcl::PointCloud<Point>);
  for (std::size_t i = 0; i < surface.points.size(); ++i) {
    Point p;
    p.getVector3fMap() = surface.points[i];
    if constexpr (std::is_same_v<Point, pcl::PointNormal>) p.getNormalVector3fMap() = surface.normals[i];
    target->push_back(p);
  }
  icp.setInputTarget(target);
  icp.setMaxCorrespondenceDistance(kRule.max_correspondence_mm);
  icp.setMaximumIterations(kRule.max_iterations);
  icp.setTransformationEpsilon(kRule.converged_translation_mm * kRule.converged_translation_mm);
  icp.setTransformationRotationEpsilon(std::cos(kRule.converged_rotation_rad));
  icp.setEuclideanFitnessEpsilon(-1);
  icp.getConvergeCriteria()->setAbsoluteMSE(-1);
  runTrackingSteps(state, [&icp](const std::vector<Eigen::Vector3f>& points, const geometry::Rigid3& guess) {
    typename pcl::PointCloud<Point>::Ptr source(new pcl::PointCloud<Point>);
    for (const Eigen::Vector3f& q : points) {
      Point p;
      p.getVector3fMap() = q;
      source->push_back(p);
    }
    icp.setInputSource(source);
    pcl::PointCloud<Point> aligned;
    icp.align(aligned, guess.inverse().matrix().cast<float>());  // femur_from_cam: the scene onto the model
    const auto femur_from_cam = geometry::Rigid3::fromMatrix(icp.getFinalTransformation().template cast<double>(), 1e-3);
    return StepResult{femur_from_cam.inverse(), icp.iterations()};
  });
}

void BM_PclIcpPointToPlane(benchmark::State& state) {
  CountingIcp<pcl::IterativeClosestPointWithNormals<pcl::PointNormal, pcl::PointNormal>> icp;
  runPclTrackingSteps<pcl::PointNormal>(state, icp);
}
BENCHMARK(BM_PclIcpPointToPlane)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

void BM_PclIcpPointToPoint(benchmark::State& state) {
  CountingIcp<pcl::IterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ>> icp;
  runPclTrackingSteps<pcl::PointXYZ>(state, icp);
}
BENCHMARK(BM_PclIcpPointToPoint)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

const bench::Open3dIcp& open3dIcp() {
  static const bench::Open3dIcp icp(fixture().model->surface().points, fixture().model->surface().normals);
  return icp;
}

// Open3D's point-to-plane estimation with the Huber kernel we use, on its k-d tree built once, the shared rule.
void BM_Open3dIcpPointToPlane(benchmark::State& state) {
  bench::useOneOpenMpThread();
  runTrackingSteps(state, [](const std::vector<Eigen::Vector3f>& points, const geometry::Rigid3& guess) {
    const bench::BaselineIcpResult r = open3dIcp().alignSameRule(points, guess.inverse().matrix(), kRule);
    return StepResult{geometry::Rigid3::fromMatrix(r.femur_from_cam, 1e-3).inverse(), r.iterations};
  });
}
BENCHMARK(BM_Open3dIcpPointToPlane)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

// Open3D's RegistrationICP as a user calls it: its k-d tree built in every call, its own stopping rule.
void BM_Open3dRegistrationIcp(benchmark::State& state) {
  bench::useOneOpenMpThread();
  runTrackingSteps(state, [](const std::vector<Eigen::Vector3f>& points, const geometry::Rigid3& guess) {
    const bench::BaselineIcpResult r = open3dIcp().alignOneCall(points, guess.inverse().matrix(), kRule);
    return StepResult{geometry::Rigid3::fromMatrix(r.femur_from_cam, 1e-3).inverse(), r.iterations};
  });
}
BENCHMARK(BM_Open3dRegistrationIcp)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

// Global registration (no initial pose) on the 100 femur poses of tracker_test.cpp (core/registration/random_poses.h:
// turned about the head, on or above the table), within 45 deg of the working view (argument 45) and in uniformly
// random orientations (180); one pose per iteration. Counters: the mean, median and slowest time per pose (ms), the
// share found (within 2 mm at the entry) and the number of wrong poses accepted.
void BM_GlobalRegistration(benchmark::State& state) {
  const Fixture& f = fixture();
  const double turn_deg = double(state.range(0));
  struct Scene {
    std::vector<Eigen::Vector3f> points;
    geometry::Rigid3 truth;
  };
  std::vector<Scene> scenes;
  {
    const sim::Scenario base = sim::loadScenario(kSource / "resources/scenarios/register-depth.json", kSource / "resources").scenario;
    sim::OperatingRoom room(hipnav::registration::testing::randomPoses(base, 100, 11, turn_deg).scenario);
    for (std::uint64_t k = 1; k <= 100; ++k) {
      const sim::Truth t = room.truth(double(k));
      scenes.push_back({cropToRoi(room.renderDepth(k), kRoi, 2), t.world_from_cam.inverse() * t.world_from_femur});
    }
  }
  std::size_t k = 0;
  std::vector<double> times;
  int found = 0, wrong = 0;
  for (auto _ : state) {
    const GlobalResult g = registerGlobally(scenes[k].points, *f.model);
    state.PauseTiming();
    const double tre = (g.cam_from_femur * f.plan.plan.entry_mm - scenes[k].truth * f.plan.plan.entry_mm).norm();
    found += g.success && tre < 2.0;
    wrong += g.success && tre >= 2.0;
    times.push_back(g.time_ms);
    k = (k + 1) % scenes.size();
    state.ResumeTiming();
  }
  std::sort(times.begin(), times.end());
  double sum = 0;
  for (double t : times) sum += t;
  state.counters["mean_ms"] = sum / double(times.size());
  state.counters["median_ms"] = times[times.size() / 2];
  state.counters["slowest_ms"] = times.back();
  state.counters["over_500ms"] = double(std::count_if(times.begin(), times.end(), [](double t) { return t > 500; }));
  state.counters["success"] = double(found) / double(times.size());
  state.counters["wrong"] = wrong;
}
BENCHMARK(BM_GlobalRegistration)->Arg(45)->Arg(180)->ArgName("max_turn_deg")->Unit(benchmark::kMillisecond)->Iterations(100);

}  // namespace

BENCHMARK_MAIN();
