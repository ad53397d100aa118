// The ToF target tracker on simulated frames: pose against ground truth, and bad frames.
#include "tracking/ir/tof_tracker.h"

#include <gtest/gtest.h>

#include "sim/operating_room.h"
#include "support/temp_dir.h"

namespace hipnav::tracking::ir {
namespace {

using hipnav::testing::sourceDir;

TEST(TofTargetTracker, ProbeAccuracy) {
  sim::Scenario s = sim::defaultScenario(sourceDir() / "resources");
  s.motion.kind = sim::MotionSpec::Kind::gentle;
  s.drill.enabled = false;
  sim::OperatingRoom room(s);
  for (IrMethod method : {IrMethod::rigid, IrMethod::lines}) {
    TofTrackerOptions options;
    options.method = method;
    TofTargetTracker tracker({s.ir_targets.front().definition}, options);
    double sum_t = 0, sum_r = 0, max_t = 0;
    int ok = 0;
    for (std::uint64_t seq = 0; seq < 60; ++seq) {
      const auto frame = room.renderTof(seq);
      const auto truth = room.truth(seq / room.tofRateHz());
      const auto result = tracker.track(frame);
      const auto& pose = result.targets.front();
      if (seq < 3) {
        const geometry::Rigid3 tof_from_target = truth.world_from_tof.inverse() * truth.world_from_ir_target.begin()->second;
        for (const auto& sphere : s.ir_targets.front().definition.spheres_mm) {
          const Eigen::Vector3d c = tof_from_target * sphere;
          double best = 1e9; Eigen::Vector3d bp;
          for (const auto& p : result.points_mm) if ((p - c).norm() < best) { best = (p - c).norm(); bp = p; }
          const Eigen::Vector3d d = bp - c;
          const Eigen::Vector3d ray = c.normalized();
          std::printf("  sphere at z %.1f: error %.2f mm (along ray %.2f, lateral %.2f)\n", c.z(), best, d.dot(ray), (d - d.dot(ray) * ray).norm());
        }
      }
      if (pose.status != TargetStatus::ok) {
        std::printf("frame %d: %s %s (blobs %d kept %d points %zu)\n", int(seq), targetStatusName(pose.status), pose.reason.c_str(),
                    result.blobs_found, result.blobs_kept, result.points_mm.size());
        continue;
      }
      ++ok;
      const geometry::Rigid3 expected = truth.world_from_tof.inverse() * truth.world_from_ir_target.begin()->second;
      const double dt = (pose.sensor_from_target.translation() - expected.translation()).norm();
      const double dr = Eigen::AngleAxisd(pose.sensor_from_target.rotation() * expected.rotation().inverse()).angle() * 57.3;
      sum_t += dt;
      sum_r += dr;
      max_t = std::max(max_t, dt);
      if (seq == 0) std::printf("times: bin %.3f blobs %.3f unproj %.3f rec %.3f total %.3f ms\n", result.times.binarize_ms,
                                result.times.blobs_ms, result.times.unproject_ms, result.times.reconstruct_ms, result.times.total_ms);
    }
    std::printf("%s: ok %d/60, mean translation error %.3f mm (max %.3f), rotation %.3f deg\n", irMethodName(method), ok,
                sum_t / ok, max_t, sum_r / ok);
  }
}

}  // namespace
}  // namespace hipnav::tracking::ir
