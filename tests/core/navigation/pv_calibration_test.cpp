// The headset's pv camera refined against its ToF from the pv calibration tool (four tags on a plate, four IR
// spheres around it) turned in a divot (pivot, then spin) while the headset watches it: the simulator publishes
// the pv's factory extrinsics with their error (pv-calibration.json sets calibration_errors.scale 1); the refined
// ir_from_pv is measured against the simulator's true one.
#include "navigation/pv_calibration.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>

#include "base/error.h"
#include "sim/operating_room.h"
#include "setup/live_setup.h"
#include "sim/scenario.h"
#include "support/temp_dir.h"

namespace hipnav::navigation {
namespace {

using geometry::Rigid3;
using hipnav::testing::sourceDir;
constexpr double kDeg = 180 / M_PI;

sim::Scenario pvScenario() {
  return sim::loadScenario(sourceDir() / "resources/scenarios/pv-calibration.json", sourceDir() / "resources").scenario;
}

// Feeds the collector every `pv_step`-th pv frame within [from_s, to_s) and the two ToF frames around each.
void collect(sim::OperatingRoom& room, PvCalibrationCollector& collector, double from_s, double to_s, int pv_step = 3) {
  const double pv_hz = room.pvRateHz(), tof_hz = room.tofRateHz();
  std::uint64_t last_tof = UINT64_MAX;
  for (auto k = static_cast<std::uint64_t>(from_s * pv_hz); static_cast<double>(k) / pv_hz < to_s; k += static_cast<std::uint64_t>(pv_step)) {
    const auto before = static_cast<std::uint64_t>(static_cast<double>(k) / pv_hz * tof_hz);
    for (std::uint64_t j = before; j <= before + 1; ++j)
      if (last_tof == UINT64_MAX || j > last_tof) {
        collector.addTof(room.renderTof(j));
        last_tof = j;
      }
    collector.addPv(room.renderPv(k));
  }
}

model::MarkerDefinition plate() { return model::loadMarker(sourceDir() / "resources/tools/pv_calibration_plate.json"); }
model::IrTargetDefinition spheres() { return model::loadIrTarget(sourceDir() / "resources/tools/ir_target_pv_plate.json"); }

TEST(PvCalibration, TheToolTurnedInViewRefinesThePvAgainstTheTof) {
  const sim::Scenario s = pvScenario();
  sim::OperatingRoom room(s);
  PvCalibrationCollector collector(plate(), spheres());
  collect(room, collector, s.drill.prepare_s, s.drill.prepare_s + s.drill.pivot_s + s.drill.spin_s);
  const sim::RigCalibration& on_file = room.publishedCalibration();
  const sim::RigCalibration& truth = room.trueCalibration();
  const PvCalibrationResult r = collector.calibrate(on_file.holo_from_tof);
  const Rigid3 true_ir_from_pv = truth.holo_from_tof.inverse() * truth.holo_from_pv;
  const Rigid3 factory = on_file.holo_from_tof.inverse() * on_file.holo_from_pv;
  const double error_mm = geometry::translationDistance(r.ir_from_pv, true_ir_from_pv);
  const double error_deg = geometry::rotationDistance(r.ir_from_pv, true_ir_from_pv) * kDeg;
  const double factory_mm = geometry::translationDistance(factory, true_ir_from_pv);
  const double factory_deg = geometry::rotationDistance(factory, true_ir_from_pv) * kDeg;
  std::printf("%zu pairs (marker in %d of %d pv frames, target in %d of %d ToF frames), residual %.3f mm / %.3f deg RMS: "
              "ir_from_pv %.3f mm, %.3f deg from the truth (predicted %.2f mm, %.3f deg 1 sigma); the factory's %.3f mm, %.3f deg\n",
              r.pairs.size(), r.markers_seen, r.pv_frames, r.targets_seen, r.ir_frames, r.fit.rms_mm, r.fit.rms_rad * kDeg,
              error_mm, error_deg, r.predicted.mm, r.predicted.deg, factory_mm, factory_deg);
  EXPECT_GE(r.pairs.size(), 30u);
  EXPECT_GT(factory_mm, 1.0) << "the scenario publishes a factory error worth refining";
  EXPECT_LT(error_mm, 3 * std::sqrt(3.0) * r.predicted.mm) << "within the prediction (3 sigma of a 3-D error)";
  EXPECT_LT(error_deg, factory_deg / 2);
  // Where the tool was shown the pv and the ToF agree to a few tenths of a mm (the factory's: 2-3 mm).
  const Eigen::Vector3d at_tool(0, 0, r.mean_distance_mm);
  const double at_tool_mm = (r.ir_from_pv * at_tool - true_ir_from_pv * at_tool).norm();
  std::printf("at the tool's mean distance (%.0f mm) %.3f mm; the factory's %.3f mm\n", r.mean_distance_mm, at_tool_mm,
              (factory * at_tool - true_ir_from_pv * at_tool).norm());
  EXPECT_LT(at_tool_mm, 0.5);
  EXPECT_LT(error_deg, 3 * std::sqrt(3.0) * r.predicted.deg);
  EXPECT_TRUE(r.holo_from_pv.isApprox(on_file.holo_from_tof * r.ir_from_pv));
}

// The same tool against the stereo pair (its spheres in the grey cameras), the other IR sensor a lab may track with:
// the result is relative to holo_from_stereo_left.
TEST(PvCalibration, AgainstTheStereoPairToo) {
  sim::Scenario s = pvScenario();
  s.tof.enabled = false;
  s.stereo.enabled = true;
  sim::OperatingRoom room(s);
  PvCalibrationOptions options;
  options.sensor = IrSensor::stereo;
  PvCalibrationCollector collector(plate(), spheres(), options);
  const double from = s.drill.prepare_s, to = from + s.drill.pivot_s + s.drill.spin_s;
  for (auto k = static_cast<std::uint64_t>(from * 30); static_cast<double>(k) / 30 < to; k += 3) {
    collector.addStereo(room.renderStereo(k - 1));  // both at 30 Hz, at the same instants: the pair around pv k
    collector.addStereo(room.renderStereo(k));
    collector.addPv(room.renderPv(k));
  }
  EXPECT_THROW(collector.addTof(room.renderTof(0)), InvalidInput);
  const sim::RigCalibration& on_file = room.publishedCalibration();
  const sim::RigCalibration& truth = room.trueCalibration();
  const PvCalibrationResult r = collector.calibrate(on_file.holo_from_stereo_left);
  const Rigid3 true_ir_from_pv = truth.holo_from_stereo_left.inverse() * truth.holo_from_pv;
  const Rigid3 factory = on_file.holo_from_stereo_left.inverse() * on_file.holo_from_pv;
  const Eigen::Vector3d& at_tool = r.predicted.about_mm;
  const double at_tool_mm = (r.ir_from_pv * at_tool - true_ir_from_pv * at_tool).norm();
  const double error_deg = geometry::rotationDistance(r.ir_from_pv, true_ir_from_pv) * kDeg;
  std::printf("stereo: %zu pairs, %.3f mm at the tool (the factory's %.3f mm), %.3f deg (the factory's %.3f deg)\n", r.pairs.size(),
              at_tool_mm, (factory * at_tool - true_ir_from_pv * at_tool).norm(), error_deg,
              geometry::rotationDistance(factory, true_ir_from_pv) * kDeg);
  EXPECT_EQ(r.predicted.relative_to, "holo_from_stereo_left");
  EXPECT_LT(at_tool_mm, 0.5);
  EXPECT_LT(error_deg, 3 * std::sqrt(3.0) * r.predicted.deg);
}

// The shipped lab rig files (scripts/calibrate-lab-rig.sh) are the default rig's calibrations: over any scenario's
// published factory errors (scale 1, the default seed) the pv agrees with its IR sensor where the drill works and
// marker2's mount is the truth's, to tenths of a mm. Fails when the rig's draw changes and the files are stale.
TEST(LabRig, TheShippedFilesCalibrateTheDefaultRig) {
  sim::Scenario s = sim::loadScenario(sourceDir() / "resources/scenarios/navigate-cube.json", sourceDir() / "resources").scenario;
  s.calibration_errors.scale = 1;
  const sim::OperatingRoom room(s);
  const sim::RigCalibration& truth = room.trueCalibration();
  for (const auto& [file, sensor] : {std::pair{"lab-tof.json", &sim::RigCalibration::holo_from_tof},
                                     std::pair{"lab-stereo.json", &sim::RigCalibration::holo_from_stereo_left}}) {
    RigCalibration rig = setup::navigationRig(room.publishedCalibration());
    const Rigid3 factory_pv = rig.holo_from_pv;
    applyRigCalibrationUpdate(rig, loadRigCalibrationUpdate(sourceDir() / "resources/rig" / file));
    const Rigid3 published_sensor = room.publishedCalibration().*sensor, true_sensor = truth.*sensor;
    const Eigen::Vector3d drill_in_pv(0, 0, 600);  // where the drill works
    auto at_drill = [&](const Rigid3& holo_from_pv) {
      return ((published_sensor.inverse() * holo_from_pv) * drill_in_pv - (true_sensor.inverse() * truth.holo_from_pv) * drill_in_pv).norm();
    };
    const double base_mm = geometry::translationDistance(rig.base_from_marker2, truth.base_from_marker2);
    std::printf("%s: the pv against its sensor %.3f mm at 600 mm (factory %.3f mm); marker2 %.3f mm\n", file, at_drill(rig.holo_from_pv),
                at_drill(factory_pv), base_mm);
    EXPECT_LT(at_drill(rig.holo_from_pv), 0.5) << file;
    EXPECT_GT(at_drill(factory_pv), 1.0) << file << ": the factory's is worth calibrating";
    EXPECT_LT(base_mm, 0.5) << file;
  }
}

// The spin alone turns the tool about one line: the offset along it is unknown, and the calibration says so.
TEST(PvCalibration, RefusesMotionAboutOneAxisWithTheReason) {
  const sim::Scenario s = pvScenario();
  sim::OperatingRoom room(s);
  PvCalibrationCollector collector(plate(), spheres());
  const double spin_from = s.drill.prepare_s + s.drill.pivot_s;
  collect(room, collector, spin_from + 0.2, spin_from + s.drill.spin_s - 0.2);
  try {
    collector.calibrate(room.publishedCalibration().holo_from_tof);
    FAIL() << "a spin about one axis calibrated";
  } catch (const InvalidInput& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("cannot calibrate"));
    std::printf("%s\n", e.what());
  }
}

TEST(PvCalibration, NamesWhatWasNeverSeen) {
  const sim::Scenario s = pvScenario();
  sim::OperatingRoom room(s);
  PvCalibrationCollector no_pv(plate(), spheres());
  no_pv.addTof(room.renderTof(30));
  EXPECT_THROW(
      {
        try {
          no_pv.calibrate(Rigid3());
        } catch (const InvalidInput& e) {
          EXPECT_THAT(e.what(), ::testing::HasSubstr("was not seen"));
          throw;
        }
      },
      InvalidInput);
  model::MarkerDefinition empty = plate();
  empty.tags.clear();
  EXPECT_THROW(PvCalibrationCollector(empty, spheres()), InvalidInput);
  PvCalibrationOptions bad;
  bad.max_gap_s = 0;
  EXPECT_THROW(PvCalibrationCollector(plate(), spheres(), bad), InvalidInput);
}

}  // namespace
}  // namespace hipnav::navigation
