// Tracking integrity of the IR trackers: no wrong pose reported as ok across a robustness sweep (distance,
// spurious spots, depth noise, an occluded sphere, motion), and a predicted error that covers the true one.
// The truth comes from the simulator's scene, which the trackers never see.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "navigation/pose_track.h"
#include "sim/operating_room.h"
#include "support/temp_dir.h"
#include "tracking/ir/sphere_visibility.h"
#include "tracking/ir/stereo_tracker.h"
#include "tracking/ir/tof_tracker.h"

namespace hipnav::tracking::ir {
namespace {

using geometry::Rigid3;
using hipnav::testing::sourceDir;

constexpr double kDeg = 3.14159265358979323846 / 180;

struct Cell {
  std::string name;
  double distance_mm = 800;
  int spurious = 3;
  double noise_mm = 1.0;
  bool occluded = false;
  double speed_mm_s = 0;
  bool stereo = false;
  std::uint64_t seed = 7;
};

struct CellResult {
  int frames = 0, ok = 0;
  double mean_mm = 0, p99_mm = 0, max_mm = 0, max_deg = 0;
  int wrong_ok = 0;          // ok and more than 3 mm or 2.5 deg from the truth
  int covered_position = 0;  // ok frames whose true origin error is within the predicted one
  int covered_rotation = 0;
  double median_looseness = 0;  // predicted / true origin error, median over ok frames
  int first_ok = -1;            // the frame the path first said ok (its acquisition)
  double tracked() const { return frames ? static_cast<double>(ok) / frames : 0; }
  // Once acquired: of the frames from the first ok on.
  double trackedSinceAcquired() const { return first_ok >= 0 ? static_cast<double>(ok) / (frames - first_ok) : 0; }
};

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(std::ceil(q * static_cast<double>(v.size())) - 1))];
}

sim::Scenario cellScenario(const Cell& cell) {
  sim::Scenario s = sim::defaultScenario(sourceDir() / "resources");
  s.seed = cell.seed;
  s.drill.enabled = false;
  s.depth_camera.enabled = false;
  s.color_camera.enabled = false;
  s.pv_camera.enabled = false;
  s.tof.distance_mm = cell.distance_mm;
  s.tof.depth_noise_mm = cell.noise_mm;
  s.tof.spurious_reflections = cell.spurious;
  s.stereo.enabled = cell.stereo;
  s.stereo.spurious_reflections = cell.spurious;
  s.sphere_occluder.enabled = cell.occluded;
  s.sphere_occluder.sphere = 2;
  if (cell.speed_mm_s > 0) {
    // Back and forth 60 mm along the table's x, then y, turning 8 degrees each way, at the cell's speed.
    const Rigid3 start = sim::OperatingRoom(s).truth(0).world_from_femur;
    const double leg_s = 60 / cell.speed_mm_s;
    const Eigen::Vector3d offsets[4] = {{60, 0, 0}, {0, 0, 0}, {0, 60, 0}, {0, 0, 0}};
    s.motion.kind = sim::MotionSpec::Kind::keyframes;
    s.motion.keyframes.push_back({0, start});
    for (int k = 1; k <= 16; ++k) {
      const Eigen::Vector3d offset = offsets[(k - 1) % 4];
      const double turn = (k % 2 ? 8 : 0) * kDeg;
      s.motion.keyframes.push_back({k * leg_s, Rigid3::fromAxisAngle(Eigen::Vector3d(0, 0, turn), offset) * start});
    }
  } else {
    s.motion.kind = sim::MotionSpec::Kind::gentle;
  }
  return s;
}

// Errors of the ok poses of one path (per frame, or filtered) against the truth.
class Accumulator {
 public:
  void frame(bool ok, const Rigid3& pose, double predicted_mm, double predicted_deg, const Rigid3& expected) {
    ++out_.frames;
    if (!ok) return;
    if (out_.first_ok < 0) out_.first_ok = out_.frames - 1;
    ++out_.ok;
    const double error_mm = (pose.translation() - expected.translation()).norm();
    const double error_deg = (pose.inverse() * expected).rotationAngle() / kDeg;
    errors_.push_back(error_mm);
    out_.max_mm = std::max(out_.max_mm, error_mm);
    out_.max_deg = std::max(out_.max_deg, error_deg);
    out_.wrong_ok += error_mm > 3.0 || error_deg > 2.5;
    out_.covered_position += error_mm <= predicted_mm;
    out_.covered_rotation += error_deg <= predicted_deg;
    looseness_.push_back(predicted_mm / std::max(error_mm, 1e-3));
  }
  CellResult result() const {
    CellResult r = out_;
    double sum = 0;
    for (double e : errors_) sum += e;
    r.mean_mm = errors_.empty() ? 0 : sum / static_cast<double>(errors_.size());
    r.p99_mm = percentile(errors_, 0.99);
    r.median_looseness = percentile(looseness_, 0.5);
    return r;
  }

 private:
  CellResult out_;
  std::vector<double> errors_, looseness_;
};

// The sweep's budget: an ok pose must be within 3 mm and 2.5 degrees, as it predicts.
constexpr double kBudgetMm = 3.0, kBudgetDeg = 2.5;

struct CellResults {
  CellResult per_frame, filtered;
};

// Every frame through the tracker, then two paths: each pose on its own within the sweep's budget, and the ok or
// uncertain poses through the pose track (patient limits, filter on) whose filtered prediction is within it.
CellResults runCell(const Cell& cell, int frames) {
  sim::OperatingRoom room(cellScenario(cell));
  const auto& target = room.scenario().ir_targets.front().definition;
  TofTargetTracker tof({target});
  StereoTargetTracker stereo({target});
  navigation::PoseTrackOptions track_options = navigation::PoseTrackOptions::patient();
  track_options.filter = true;
  navigation::PoseTrack track(track_options);
  Accumulator per_frame, filtered;
  const double rate = cell.stereo ? room.stereoRateHz() : room.tofRateHz();
  for (int seq = 0; seq < frames; ++seq) {
    const sim::Truth truth = room.truth(seq / rate);
    const IrTrackingResult r = cell.stereo ? stereo.track(room.renderStereo(static_cast<std::uint64_t>(seq)))
                                           : tof.track(room.renderTof(static_cast<std::uint64_t>(seq)));
    const Rigid3 world_from_sensor = cell.stereo ? truth.world_from_stereo_left : truth.world_from_tof;
    const Rigid3 expected = world_from_sensor.inverse() * truth.world_from_ir_target.at(target.name);
    const TargetPose& pose = r.targets.front();
    const bool ok = pose.status == TargetStatus::ok;
    per_frame.frame(ok && pose.predicted_error_mm <= kBudgetMm && pose.predicted_rotation_deg <= kBudgetDeg, pose.sensor_from_target,
                    pose.predicted_error_mm, pose.predicted_rotation_deg, expected);
    // The track weighs each pose by its covariance, so an uncertain one (identified, fitted, only too noisy on its
    // own) still adds what it knows.
    if (!ok && pose.status != TargetStatus::uncertain) {
      filtered.frame(false, {}, 0, 0, expected);
      continue;
    }
    const navigation::TrackedPose t = track.update(pose.sensor_from_target, pose.covariance, seq / rate);
    const double mm = geometry::predictedErrorMm(t.covariance, t.pose, Eigen::Vector3d::Zero()), deg = geometry::predictedRotationDeg(t.covariance);
    filtered.frame(t.verdict == navigation::TrackVerdict::ok && mm <= kBudgetMm && deg <= kBudgetDeg, t.pose, mm, deg, expected);
  }
  return {per_frame.result(), filtered.result()};
}

void print(const Cell& cell, const char* path, const CellResult& r) {
  std::printf("| %-22s | %-9s | %5.1f %% (%5.1f %% from %.2f s) | %.2f mm | %.2f mm | %.2f mm | %.2f deg | %d | %.1f %% | %.1f %% | %.1f |\n", cell.name.c_str(), path,
              100 * r.tracked(), 100 * r.trackedSinceAcquired(), r.first_ok / 30.0, r.mean_mm, r.p99_mm, r.max_mm, r.max_deg, r.wrong_ok,
              r.ok ? 100.0 * r.covered_position / r.ok : 0.0, r.ok ? 100.0 * r.covered_rotation / r.ok : 0.0, r.median_looseness);
  std::fflush(stdout);
}

std::vector<Cell> sweepCells(bool stereo) {
  std::vector<Cell> cells;
  auto add = [&](std::string name, auto change) {
    Cell c;
    c.stereo = stereo;
    c.name = std::move(name);
    change(c);
    cells.push_back(c);
  };
  add("800 mm (base)", [](Cell&) {});
  for (double d : {300.0, 500.0, 1000.0}) add(std::to_string(static_cast<int>(d)) + " mm", [d](Cell& c) { c.distance_mm = d; });
  for (int n : {0, 6, 12}) add(std::to_string(n) + " spurious spots", [n](Cell& c) { c.spurious = n; });
  for (double noise : {0.5, 2.0, 3.0})
    add("depth noise " + std::to_string(noise).substr(0, 3) + " mm", [noise](Cell& c) { c.noise_mm = noise; });
  add("one sphere occluded", [](Cell& c) { c.occluded = true; });
  for (double v : {100.0, 200.0}) add(std::to_string(static_cast<int>(v)) + " mm/s", [v](Cell& c) { c.speed_mm_s = v; });
  return cells;
}

void runSweep(bool stereo, int frames) {
  std::printf("| cell | path | tracked (since acquired, from) | mean | p99 | max | max rotation | ok > 3 mm or 2.5 deg | position within predicted | rotation within predicted | predicted / true |\n");
  int ok = 0, covered = 0;
  for (const Cell& cell : sweepCells(stereo)) {
    const CellResults r = runCell(cell, frames);
    print(cell, "per frame", r.per_frame);
    print(cell, "filtered", r.filtered);
    for (const CellResult* path : {&r.per_frame, &r.filtered}) {
      EXPECT_EQ(path->wrong_ok, 0) << cell.name;
      ok += path->ok;
      covered += path->covered_position;
    }
    // Near the sensor the budget holds nearly every frame (the ToF's per-frame rotation is too uncertain for
    // 2.5 degrees beyond about 600 mm; the stereo pair's is not).
    if (cell.name == "500 mm" || (stereo && cell.name == "800 mm (base)")) EXPECT_GE(r.per_frame.tracked(), 0.95) << cell.name;
    // The target at 800 mm, on the filtered path once it has acquired the target.
    if (cell.name == "800 mm (base)") {
      EXPECT_LE(r.filtered.p99_mm, 1.5);
      EXPECT_GE(r.filtered.trackedSinceAcquired(), 0.95);
      EXPECT_LT(r.filtered.first_ok, 30) << "acquired within a second";
    }
  }
  // Pooled over the sweep: the prediction covers the true error in 99 % of the ok frames.
  EXPECT_GE(covered, 0.99 * ok);
}

// A sphere hidden by something nearer is explained by the depth image; one that vanished with nothing in front of
// it (its bright pixels erased, the depth left as it was) is not, and three spheres are then not trusted.
TEST(IrIntegrity, AHiddenSphereMustBeExplainedByTheImage) {
  Cell cell;
  cell.distance_mm = 500;
  cell.spurious = 0;
  cell.occluded = true;
  sim::OperatingRoom occluded_room(cellScenario(cell));
  const auto& target = occluded_room.scenario().ir_targets.front().definition;
  TofTargetTracker tracker({target});
  const TargetPose hidden = tracker.track(occluded_room.renderTof(0)).targets.front();
  EXPECT_EQ(hidden.status, TargetStatus::ok) << hidden.reason;
  EXPECT_EQ(hidden.spheres_used, 3);
  EXPECT_EQ(hidden.point_of_sphere[2], -1);
  EXPECT_NE(hidden.hidden_sphere.find("occluded"), std::string::npos) << hidden.hidden_sphere;

  cell.occluded = false;
  sim::OperatingRoom room(cellScenario(cell));
  sensors::TofFrame frame = room.renderTof(0);
  ASSERT_EQ(tracker.track(frame).targets.front().spheres_used, 4);
  const sim::Truth truth = room.truth(0);
  const Eigen::Vector3d sphere = truth.world_from_tof.inverse() * truth.world_from_ir_target.at(target.name) * target.spheres_mm[2];
  const auto pixel = projectThroughMap(*frame.unprojection, sphere);
  ASSERT_TRUE(pixel);
  for (int r = static_cast<int>(pixel->y()) - 6; r <= static_cast<int>(pixel->y()) + 6; ++r)
    for (int c = static_cast<int>(pixel->x()) - 6; c <= static_cast<int>(pixel->x()) + 6; ++c) frame.reflectivity.at(r, c) = 90;
  const TargetPose vanished = tracker.track(frame).targets.front();
  EXPECT_EQ(vanished.status, TargetStatus::inconsistent) << vanished.reason;
  EXPECT_NE(vanished.reason.find("should be visible"), std::string::npos) << vanished.reason;
}

TEST(IrIntegrity, TofSweepReportsNoWrongPoseAsOk) { runSweep(false, 240); }
TEST(IrIntegrity, StereoSweepReportsNoWrongPoseAsOk) { runSweep(true, 240); }

}  // namespace
}  // namespace hipnav::tracking::ir
