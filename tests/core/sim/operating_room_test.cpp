// The simulator's sensor models checked against their own geometry, and determinism by seed.
#include "sim/operating_room.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "base/error.h"
#include "sim/room_math.h"
#include "sim/scenario.h"
#include "support/temp_dir.h"

namespace hipnav::sim {
namespace {

using hipnav::testing::sourceDir;
using hipnav::testing::TempDir;
using hipnav::testing::writeFile;
using ::testing::HasSubstr;

Scenario noiseFree() {
  Scenario s = defaultScenario(sourceDir() / "resources");
  s.tof.depth_noise_mm = 0;
  s.tof.spurious_reflections = 0;
  s.tof.saturated_invalid_fraction = 0;
  s.tof.flying_pixel_fraction = 0;
  s.depth_camera.noise_coefficient_per_mm = 0;
  s.depth_camera.quantisation_at_5m_mm = 0;
  s.depth_camera.missing_fraction = 0;
  return s;
}

TEST(OperatingRoom, SphereBlobCentresAndDepthsMatchTheSpheres) {
  OperatingRoom room(noiseFree());
  const sensors::TofFrame frame = room.renderTof(0);
  const Truth truth = room.truth(0);
  const auto& map = *frame.unprojection;
  const double f = 1.0 / (map.u.at(0, 1) - map.u.at(0, 0));
  const auto& placement = room.scenario().ir_targets.front();
  const geometry::Rigid3 tof_from_target =
      truth.world_from_tof.inverse() * truth.world_from_ir_target.at(placement.definition.name);
  const double radius = placement.definition.sphere_diameter_mm / 2;
  for (const auto& sphere_in_target : placement.definition.spheres_mm) {
    const Eigen::Vector3d c = tof_from_target * sphere_in_target;
    const double col0 = map.valid_centre_col + f * c.x() / c.z(), row0 = map.valid_centre_row + f * c.y() / c.z();
    double sum = 0, sum_col = 0, sum_row = 0;
    for (int row = static_cast<int>(row0) - 6; row <= static_cast<int>(row0) + 6; ++row)
      for (int col = static_cast<int>(col0) - 6; col <= static_cast<int>(col0) + 6; ++col) {
        const double v = frame.reflectivity.at(row, col);
        if (v < 250) continue;
        sum += v;
        sum_col += v * col;
        sum_row += v * row;
      }
    ASSERT_GT(sum, 0) << "sphere not seen";
    const double col = sum_col / sum, row = sum_row / sum;
    EXPECT_NEAR(col, col0, 0.3);
    EXPECT_NEAR(row, row0, 0.3);
    // The pixel at the blob centre sees the sphere's front: Z * [u, v, 1] lies on its surface.
    const int pc = static_cast<int>(std::lround(col)), pr = static_cast<int>(std::lround(row));
    const double z = frame.depth_mm.at(pr, pc);
    ASSERT_GT(z, 0);
    const Eigen::Vector3d p = z * Eigen::Vector3d(map.u.at(pr, pc), map.v.at(pr, pc), 1.0);
    EXPECT_NEAR((p - c).norm(), radius, 0.7);  // uint16 mm rounding and the pixel's offset from the apex
  }
}

TEST(OperatingRoom, StereoBlobsTriangulateToTheSphereCentres) {
  Scenario s = noiseFree();
  s.stereo.enabled = true;
  s.stereo.noise = 0;
  s.stereo.spurious_reflections = 0;
  OperatingRoom room(s);
  const sensors::StereoIrFrame frame = room.renderStereo(0);
  const Truth truth = room.truth(0);
  const auto& k = frame.left_intrinsics;
  const auto& placement = room.scenario().ir_targets.front();
  const geometry::Rigid3 left_from_target =
      truth.world_from_stereo_left.inverse() * truth.world_from_ir_target.at(placement.definition.name);
  auto centroid = [&](const sensors::ImageU8& image, double col0, double row0) {
    double sum = 0, sc = 0, sr = 0;
    for (int row = static_cast<int>(row0) - 8; row <= static_cast<int>(row0) + 8; ++row)
      for (int col = static_cast<int>(col0) - 8; col <= static_cast<int>(col0) + 8; ++col) {
        const double v = image.at(row, col) - 12.0;  // above the dark background
        if (v <= 0) continue;
        sum += v;
        sc += v * col;
        sr += v * row;
      }
    return Eigen::Vector2d(sc / sum, sr / sum);
  };
  for (const auto& sphere : placement.definition.spheres_mm) {
    const Eigen::Vector3d c = left_from_target * sphere;
    const Eigen::Vector3d c_right = frame.right_from_left * c;
    const Eigen::Vector2d l = centroid(frame.left, k.cx + k.fx * c.x() / c.z(), k.cy + k.fy * c.y() / c.z());
    const Eigen::Vector2d r =
        centroid(frame.right, k.cx + k.fx * c_right.x() / c_right.z(), k.cy + k.fy * c_right.y() / c_right.z());
    // Rectified pair: depth from disparity, then back-projection in the left camera.
    const double baseline = -frame.right_from_left.translation().x();
    const double z = k.fx * baseline / (l.x() - r.x());
    const Eigen::Vector3d p((l.x() - k.cx) * z / k.fx, (l.y() - k.cy) * z / k.fy, z);
    EXPECT_LT((p - c).norm(), 0.5) << "sphere at " << c.transpose();
  }
}

TEST(OperatingRoom, DigitizerTouchesEveryFiducialWithItsNoise) {
  TempDir dir;
  writeFile(dir / "s.json", R"({"version": 1, "motion": {"preset": "gentle"}, "digitizer": {"enabled": true}})");
  const Scenario s = loadScenario(dir / "s.json", sourceDir() / "resources").scenario;
  ASSERT_EQ(s.fiducials_mm.size(), 10u);  // the demo plan's
  OperatingRoom room(s);
  const auto& d = s.digitizer;
  const auto samples = static_cast<std::uint64_t>((d.start_s + 10 * (d.dwell_s + d.move_s)) * d.rate_hz);
  std::vector<std::string> pressed;
  double sum_sq = 0;
  int resting = 0;
  for (std::uint64_t i = 0; i < samples; ++i) {
    const sensors::DigitizerSample sample = room.renderDigitizer(i);
    const Truth truth = room.truth(static_cast<double>(i) / d.rate_hz);
    if (truth.digitizer_fiducial.empty()) continue;
    // Back into the femur frame through the truth: the fiducial, give or take the digitizer's noise.
    const Eigen::Vector3d in_femur = truth.world_from_femur.inverse() * (truth.world_from_digitizer * sample.tip_mm);
    const auto it = std::find_if(s.fiducials_mm.begin(), s.fiducials_mm.end(),
                                 [&](const auto& f) { return f.first == truth.digitizer_fiducial; });
    ASSERT_NE(it, s.fiducials_mm.end());
    const double error = (in_femur - it->second).norm();
    EXPECT_LT(error, 1.2);  // > 5 sigma per axis
    sum_sq += error * error;
    ++resting;
    if (sample.button) pressed.push_back(truth.digitizer_fiducial);
  }
  ASSERT_GT(resting, 150);
  EXPECT_NEAR(std::sqrt(sum_sq / resting), d.noise_mm, 0.15 * d.noise_mm);
  ASSERT_EQ(pressed.size(), 10u);  // one press per fiducial, in the plan's order
  for (size_t i = 0; i < pressed.size(); ++i) EXPECT_EQ(pressed[i], s.fiducials_mm[i].first);
}

// Only the femur on the table: no drill, markers or IR target in the depth camera's view.
Scenario femurOnly() {
  Scenario s = noiseFree();
  s.drill.enabled = s.marker1.enabled = s.marker2.enabled = false;
  s.ir_targets.clear();
  return s;
}

TEST(OperatingRoom, DepthPixelsBackProjectOntoTheFemurOrTheTable) {
  OperatingRoom room(femurOnly());
  const sensors::DepthFrame frame = room.renderDepth(5);
  const Truth truth = room.truth(5 / room.depthRateHz());
  const model::TriangleMesh femur = model::loadMesh(room.scenario().femur_model);
  const model::SurfaceLocator locator(femur);
  const geometry::Rigid3 femur_from_cam = truth.world_from_femur.inverse() * truth.world_from_cam;
  const auto cloud = sensors::organizedCloud(frame);
  int on_femur = 0, checked = 0;
  for (size_t i = 0; i < cloud.size(); i += 37) {
    if (!std::isfinite(cloud[i].z())) continue;
    ++checked;
    const Eigen::Vector3d p_cam = cloud[i].cast<double>();
    const double to_femur = locator.closest(femur_from_cam * p_cam).distance_mm;
    const double to_table = std::abs((truth.world_from_cam * p_cam).z() - room.tableHeightMm());
    if (to_femur < 0.6) ++on_femur;
    else EXPECT_LT(std::min(to_femur, to_table), 0.6) << "pixel " << i;
  }
  EXPECT_GT(checked, 1000);
  EXPECT_GT(on_femur, 100);  // the proximal femur fills a few percent of a 640x480 view at 700 mm
}

TEST(OperatingRoom, DepthNoiseFollowsTheQuadraticModel) {
  Scenario s = noiseFree();
  s.depth_camera.noise_coefficient_per_mm = 1.6e-6;
  OperatingRoom noisy(s);
  OperatingRoom clean(noiseFree());
  const sensors::DepthFrame a = noisy.renderDepth(0), b = clean.renderDepth(0);
  double sum_sq = 0, sum_expected = 0;
  int n = 0;
  for (size_t i = 0; i < a.depth_mm.data.size(); ++i) {
    if (!a.depth_mm.data[i] || !b.depth_mm.data[i]) continue;
    const double z = b.depth_mm.data[i], d = double(a.depth_mm.data[i]) - z;
    sum_sq += d * d;
    sum_expected += std::pow(1.6e-6 * z * z, 2) + 1.0 / 12;  // plus uint16 rounding
    ++n;
  }
  ASSERT_GT(n, 10000);
  EXPECT_NEAR(std::sqrt(sum_sq / n), std::sqrt(sum_expected / n), 0.1 * std::sqrt(sum_expected / n));
}

TEST(OperatingRoom, TheSameSeedGivesTheSameFramesBitForBit) {
  Scenario s = defaultScenario(sourceDir() / "resources");
  s.motion.kind = MotionSpec::Kind::gentle;
  OperatingRoom a(s), b(s);
  // Rendered in a different order: frames depend on (seed, stream, sequence) only.
  const auto b7 = b.renderTof(7);
  const auto a3 = a.renderTof(3), a7 = a.renderTof(7);
  EXPECT_EQ(a7.reflectivity, b7.reflectivity);
  EXPECT_EQ(a7.depth_mm, b7.depth_mm);
  EXPECT_NE(a3.depth_mm, a7.depth_mm);
  EXPECT_EQ(a.renderDepth(2).depth_mm, b.renderDepth(2).depth_mm);
  const auto b_pv = b.renderPv(40);
  EXPECT_EQ(a.renderColor(40).rgb, b.renderColor(40).rgb);
  EXPECT_EQ(a.renderPv(40).rgb, b_pv.rgb);
  EXPECT_EQ(a.renderStereo(5).left, b.renderStereo(5).left);
  EXPECT_EQ(a.renderRobot(9).base_from_ee.matrix(), b.renderRobot(9).base_from_ee.matrix());
  s.seed = 2;
  OperatingRoom c(s);
  EXPECT_NE(c.renderTof(7).depth_mm, a7.depth_mm);
  EXPECT_NE(c.renderPv(40).rgb, b_pv.rgb);
}

TEST(OperatingRoom, HexapodPresetMovesByKnownSteps) {
  Scenario s = noiseFree();
  s.motion.kind = MotionSpec::Kind::hexapod_translations;
  s.motion.step_mm = 2.0;
  s.motion.moves_per_axis = 10;
  OperatingRoom room(s);
  const Truth start = room.truth(0.1);
  EXPECT_EQ(start.hexapod_move, -1);
  const double period = s.motion.move_s + s.motion.dwell_s;
  // Settled after move k (k = 0..9 along x): displaced by (k+1) * step along world x.
  for (int k = 0; k < 10; ++k) {
    const Truth t = room.truth(s.motion.dwell_s + k * period + s.motion.move_s + 0.1);
    EXPECT_TRUE(t.settled);
    EXPECT_EQ(t.hexapod_move, k);
    const Eigen::Vector3d d = t.world_from_femur.translation() - start.world_from_femur.translation();
    EXPECT_NEAR(d.x(), 2.0 * (k + 1), 1e-9);
    EXPECT_NEAR(d.y(), 0, 1e-9);
  }
  const Truth moving = room.truth(s.motion.dwell_s + 0.5 * s.motion.move_s);
  EXPECT_FALSE(moving.settled);
  // 44 moves (4 blocks of 10 steps and a return); the programme ends back at the start.
  const double end = s.motion.dwell_s + 44 * period;
  const Truth last = room.truth(end + 1);
  EXPECT_EQ(last.hexapod_move, 43);
  EXPECT_LT(translationDistance(last.world_from_femur, start.world_from_femur), 1e-9);
  const Truth diagonal = room.truth(s.motion.dwell_s + 33 * period + s.motion.move_s + 0.1);  // 1st diagonal step
  EXPECT_EQ(diagonal.hexapod_move, 33);
  EXPECT_TRUE((diagonal.world_from_femur.translation() - start.world_from_femur.translation())
                  .isApprox(Eigen::Vector3d(2, 2, 2), 1e-12));
  // The target moves rigidly with the femur.
  const Truth later = room.truth(s.motion.dwell_s + 3 * period + 0.5);
  const auto& name = s.ir_targets.front().definition.name;
  EXPECT_TRUE((start.world_from_femur.inverse() * start.world_from_ir_target.at(name))
                  .isApprox(later.world_from_femur.inverse() * later.world_from_ir_target.at(name), 1e-12, 1e-9));
}

TEST(Scenario, FilesNameOnlyWhatDiffersAndBadFieldsAreNamed) {
  TempDir dir;
  writeFile(dir / "s.json", R"({"version": 1, "seed": 5, "tof": {"distance_mm": 800, "sensr": 1}})");
  const LoadedScenario loaded = loadScenario(dir / "s.json", sourceDir() / "resources");
  EXPECT_EQ(loaded.scenario.seed, 5u);
  EXPECT_EQ(loaded.scenario.tof.distance_mm, 800);
  EXPECT_EQ(loaded.scenario.tof.sensor, "hololens1");
  ASSERT_EQ(loaded.warnings.size(), 1u);
  EXPECT_THAT(loaded.warnings[0], HasSubstr("tof.sensr: unknown field"));

  writeFile(dir / "bad.json", R"({"version": 1, "motion": {"preset": "earthquake"}})");
  try {
    loadScenario(dir / "bad.json", sourceDir() / "resources");
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_EQ(e.field(), "motion.preset");
  }
  writeFile(dir / "twice.json", R"({"version": 1, "ir_targets": [
      {"definition": ")" + (sourceDir() / "resources/tools/ir_target_femur.json").string() + R"(", "position_in_femur_mm": [80, -60, -10]},
      {"definition": ")" + (sourceDir() / "resources/tools/ir_target_femur.json").string() + R"(", "position_in_femur_mm": [80, 60, -10]}]})");
  try {
    loadScenario(dir / "twice.json", sourceDir() / "resources");
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_EQ(e.field(), "ir_targets[1]");
  }
  writeFile(dir / "half.json", R"({"version": 1, "motion": {"preset": "hexapod-translations", "moves_per_axis": 0.5}})");
  EXPECT_THROW(loadScenario(dir / "half.json", sourceDir() / "resources"), FormatError);
  writeFile(dir / "bad2.json", R"({"version": 1, "tof": {"enabled": "yes"}})");
  EXPECT_THROW(loadScenario(dir / "bad2.json", sourceDir() / "resources"), FormatError);
  for (const char* shipped : {"demo.json", "hexapod-translations.json", "digitize-fiducials.json"}) {
    const LoadedScenario s = loadScenario(sourceDir() / "resources/scenarios" / shipped, sourceDir() / "resources");
    EXPECT_TRUE(s.warnings.empty()) << shipped << ": " << s.warnings.front();
    if (std::string(shipped) == "hexapod-translations.json") {
      EXPECT_NEAR(s.scenario.duration_s, 35.7, 1e-9);
    }
  }
}

TEST(OperatingRoom, TheDrillApproachesTheEntryAndAlignsAsScripted) {
  Scenario s = defaultScenario(sourceDir() / "resources");
  s.motion.kind = MotionSpec::Kind::gentle;  // the drill follows the moving femur
  s.drill.advance_mm = 10;
  const DrillSpec& d = s.drill;
  OperatingRoom room(s);
  auto errors = [&](double t, double* distance, double* angle_deg) {
    const Truth truth = room.truth(t);
    const geometry::Rigid3 femur_from_drill = truth.world_from_femur.inverse() * truth.world_from_drill;
    *distance = (femur_from_drill.translation() - s.entry_mm).norm();
    *angle_deg = std::acos(std::clamp(femur_from_drill.rotate(Eigen::Vector3d::UnitZ()).dot(s.direction), -1.0, 1.0)) * 180 / 3.14159265358979;
    // The cube rides on the drill; the tip is the drill frame's origin.
    EXPECT_TRUE((truth.world_from_drill * d.drill_from_cube).isApprox(truth.world_from_cube, 1e-12, 1e-9));
    return truth.drill_phase;
  };
  double distance, angle;
  const double tremor_mm = 1.5 * d.tremor_mm, tremor_deg = 1.5 * d.tremor_deg;  // sum of the tremor's axes
  EXPECT_EQ(errors(0.5 * d.start_s, &distance, &angle), "waiting");
  EXPECT_NEAR(distance, std::hypot(d.start_distance_mm, d.start_offset_mm), tremor_mm);
  EXPECT_NEAR(angle, d.start_angle_deg, tremor_deg);
  EXPECT_EQ(errors(d.start_s + 0.5 * d.approach_s, &distance, &angle), "approach");
  EXPECT_GT(distance, 5);
  EXPECT_EQ(errors(d.start_s + d.approach_s + 0.5 * d.hold_s, &distance, &angle), "hold");
  EXPECT_NEAR(distance, d.final_offset_mm, tremor_mm);
  EXPECT_NEAR(angle, d.final_angle_deg, tremor_deg);
  EXPECT_EQ(errors(d.start_s + d.approach_s + d.hold_s + 0.5 * d.advance_s, &distance, &angle), "advance");
  EXPECT_EQ(errors(d.start_s + d.approach_s + d.hold_s + d.advance_s + 0.1, &distance, &angle), "done");
  EXPECT_NEAR(distance, std::hypot(d.final_offset_mm, d.advance_mm), 0.5);  // drilled 10 mm in along its axis
  // The tremor is there: the pose differs between two instants of the hold.
  const double hold = d.start_s + d.approach_s + 1.0;
  const Truth a = room.truth(hold), b = room.truth(hold + 0.03);
  const double moved = ((a.world_from_femur.inverse() * a.world_from_drill).translation() -
                        (b.world_from_femur.inverse() * b.world_from_drill).translation()).norm();
  EXPECT_GT(moved, 0.01);
  EXPECT_LT(moved, 2 * tremor_mm);
}

// The drill's preparation: the tip still in a divot while the axis circles (pivot) and turns about itself (spin),
// then the tip on each named fiducial in turn, then the approach.
TEST(OperatingRoom, TheDrillPivotsSpinsAndTouchesFiducialsBeforeTheApproach) {
  TempDir dir;
  writeFile(dir / "s.json", R"({"version": 1, "drill": {"prepare_s": 0.5, "pivot_s": 4, "pivot_deg": 20, "spin_s": 3,
      "touch_fiducials": ["F01", "F06", "F09"], "touch_dwell_s": 1, "touch_move_s": 1, "start_s": 16}})");
  const Scenario s = loadScenario(dir / "s.json", sourceDir() / "resources").scenario;
  const DrillSpec& d = s.drill;
  EXPECT_DOUBLE_EQ(d.preparationEnd_s(), 0.5 + 4 + 3 + 3 * 2 + 1);
  ASSERT_EQ(s.touch_points_mm.size(), 3u);
  OperatingRoom room(s);
  const Eigen::Vector3d divot = room.truth(0.5).world_from_drill.translation();
  double widest_deg = 0;
  for (double t = 0.6; t < 7.5; t += 0.1) {
    const Truth truth = room.truth(t);
    EXPECT_EQ(truth.drill_phase, t < 4.5 ? "pivot" : "spin") << t;
    EXPECT_LT((truth.world_from_drill.translation() - divot).norm(), 1e-9) << t;  // the tip stays in the divot
    widest_deg = std::max(widest_deg, geometry::rotationDistance(truth.world_from_drill, room.truth(0.5).world_from_drill) * 180 / 3.14159265358979);
    if (t > 4.6) {  // spinning about the bit: the axis stays (up to the hand's tilt)
      const double axis_deg = std::acos(std::min(1.0, truth.world_from_drill.rotate(Eigen::Vector3d::UnitZ()).dot(
                                                           room.truth(0.5).world_from_drill.rotate(Eigen::Vector3d::UnitZ())))) * 180 / 3.14159265358979;
      EXPECT_LT(axis_deg, 2 * 1.5 * d.tremor_deg) << t;  // both instants shake
    }
  }
  EXPECT_GT(widest_deg, 40);  // the spin's +-60 degrees
  const char* names[] = {"F01", "F06", "F09"};
  for (int i = 0; i < 3; ++i) {
    const double t = 7.5 + 2.0 * i + 1.5;  // mid-dwell
    const Truth truth = room.truth(t);
    EXPECT_EQ(truth.drill_phase, "touch") << t;
    EXPECT_EQ(truth.drill_touching, names[i]);
    const Eigen::Vector3d tip_in_femur = truth.world_from_femur.inverse() * truth.world_from_drill.translation();
    EXPECT_LT((tip_in_femur - s.touch_points_mm[static_cast<size_t>(i)]).norm(), 1.5 * d.tremor_mm) << names[i];
  }
  EXPECT_EQ(room.truth(7.5 + 0.5).drill_phase, "moving");
  EXPECT_EQ(room.truth(15.5).drill_phase, "waiting");
  EXPECT_EQ(room.truth(16.5).drill_phase, "approach");

  for (const char* bad : {R"({"version": 1, "drill": {"pivot_s": 4, "start_s": 2}})",
                          R"({"version": 1, "drill": {"touch_fiducials": ["F99"], "start_s": 10}})",
                          R"({"version": 1, "drill": {"touch_fiducials": [3], "start_s": 10}})"}) {
    writeFile(dir / "bad.json", bad);
    EXPECT_THROW(loadScenario(dir / "bad.json", sourceDir() / "resources"), FormatError) << bad;
  }
}

// The headset reports its own pose against its spatial anchor, with a little jitter.
TEST(OperatingRoom, TheHeadsetReportsItsPoseAgainstItsAnchor) {
  Scenario s = defaultScenario(sourceDir() / "resources");
  s.headset.glance_marker2_s = 1.0;
  OperatingRoom room(s);
  for (std::uint64_t sequence : {0u, 70u, 200u}) {
    const sensors::PoseRecord pose = room.renderHeadset(sequence);
    const Truth truth = room.truth(static_cast<double>(sequence) / room.headsetRateHz());
    EXPECT_EQ(pose.dst, "anchor");
    EXPECT_EQ(pose.src, "holo");
    EXPECT_EQ(pose.header.device_time_ns, static_cast<std::int64_t>(sequence * 1e9 / 60));
    const geometry::Rigid3 exact = truth.world_from_anchor.inverse() * truth.world_from_holo;
    EXPECT_LT(geometry::translationDistance(pose.dst_from_src, exact), 5 * s.headset.pose_noise_mm) << sequence;
    EXPECT_LT(geometry::rotationDistance(pose.dst_from_src, exact), 5 * s.headset.pose_noise_deg * 3.14159265358979 / 180);
  }
  EXPECT_TRUE(room.truth(0).world_from_anchor.isApprox(room.truth(0).world_from_holo, 1e-12, 1e-9));
}

TEST(OperatingRoom, AnIrTargetOnTheDrillMovesWithItAndShinesInTheTof) {
  TempDir dir;
  writeFile(dir / "s.json", R"({"version": 1, "ir_targets": [
      {"definition": ")" + (sourceDir() / "resources/tools/ir_target_femur.json").string() + R"(", "position_mm": [80, -60, -10]},
      {"definition": ")" + (sourceDir() / "resources/tools/ir_target_drill.json").string() + R"(", "attached_to": "drill",
       "position_mm": [0, -45, -230]}]})");
  Scenario s = loadScenario(dir / "s.json", sourceDir() / "resources").scenario;
  s.tof.spurious_reflections = 0;
  OperatingRoom room(s);
  const double hold = s.drill.start_s + s.drill.approach_s + 1.0;
  const auto sequence = static_cast<std::uint64_t>(hold * room.tofRateHz());
  const Truth truth = room.truth(static_cast<double>(sequence) / room.tofRateHz());
  const geometry::Rigid3 drill_from_target = truth.world_from_drill.inverse() * truth.world_from_ir_target.at("ir_target_drill");
  EXPECT_TRUE(drill_from_target.translation().isApprox(Eigen::Vector3d(0, -45, -230), 1e-9));
  EXPECT_NEAR(drill_from_target.rotate(Eigen::Vector3d::UnitZ()).dot(-Eigen::Vector3d::UnitY()), 1, 1e-12);
  // Every sphere of both targets saturates the ToF where it projects.
  const sensors::TofFrame frame = room.renderTof(sequence);
  const auto& map = *frame.unprojection;
  const double f = 1.0 / (map.u.at(0, 1) - map.u.at(0, 0));
  int seen = 0;
  for (const auto& placement : s.ir_targets)
    for (const auto& p : placement.definition.spheres_mm) {
      const Eigen::Vector3d c = truth.world_from_tof.inverse() * (truth.world_from_ir_target.at(placement.definition.name) * p);
      const int col = static_cast<int>(std::lround(map.valid_centre_col + f * c.x() / c.z()));
      const int row = static_cast<int>(std::lround(map.valid_centre_row + f * c.y() / c.z()));
      ASSERT_TRUE(map.isValidPixel(row, col)) << placement.definition.name;
      seen += frame.reflectivity.at(row, col) >= 250;
    }
  EXPECT_EQ(seen, 8);
  // A drill target without a drill is refused.
  writeFile(dir / "no_drill.json", R"({"version": 1, "drill": {"enabled": false}, "ir_targets": [
      {"definition": ")" + (sourceDir() / "resources/tools/ir_target_drill.json").string() + R"(", "attached_to": "drill",
       "position_mm": [0, -45, -230]}]})");
  try {
    loadScenario(dir / "no_drill.json", sourceDir() / "resources");
    ADD_FAILURE();
  } catch (const FormatError& e) {
    EXPECT_EQ(e.field(), "ir_targets[0].attached_to");
  }
}

TEST(OperatingRoom, AnOccluderCrossesTheCameraConeAndTheDepthImage) {
  Scenario s = femurOnly();
  s.occluders.push_back({});
  const OccluderSpec& o = s.occluders.front();
  OperatingRoom room(s);
  auto near_pixels = [&](double t) {  // depth pixels well in front of the femur (at ~700 mm)
    const sensors::DepthFrame frame = room.renderDepth(static_cast<std::uint64_t>(t * room.depthRateHz()));
    int n = 0;
    for (auto z : frame.depth_mm.data) n += z > 0 && z < 500;
    return n;
  };
  EXPECT_FALSE(room.truth(o.start_s - 0.1).cone_blocked);
  EXPECT_TRUE(room.truth(o.start_s - 0.1).world_from_occluder.empty());
  EXPECT_EQ(near_pixels(o.start_s - 0.1), 0);
  const double middle = o.start_s + o.duration_s / 2;
  const Truth during = room.truth(middle);
  EXPECT_TRUE(during.cone_blocked);
  ASSERT_EQ(during.world_from_occluder.count("hand0"), 1u);
  // Halfway along the camera-head segment, as specified.
  const Eigen::Vector3d head = during.world_from_femur * OperatingRoom::femoralHeadInFemur();
  const Eigen::Vector3d expected = head + o.position * (during.world_from_cam.translation() - head);
  EXPECT_LT((during.world_from_occluder.at("hand0").translation() - expected).norm(), 1e-6);
  EXPECT_GT(near_pixels(middle), 20000);  // a hand at 350 mm covers a good part of the view
  EXPECT_FALSE(room.truth(o.start_s + o.duration_s + 0.1).cone_blocked);
  // At the ends of its path it is beside the cone.
  EXPECT_FALSE(room.truth(o.start_s + 0.01).cone_blocked);
  // Close to the camera, where the cone is narrow, an instrument still blocks it.
  Scenario near = femurOnly();
  near.occluders.push_back({"instrument", 1.0, 2.0, 300, 0.9});
  OperatingRoom near_room(near);
  EXPECT_TRUE(near_room.truth(2.0).cone_blocked);
  EXPECT_FALSE(near_room.truth(1.05).cone_blocked);
}

TEST(OperatingRoom, ADrillAlongAnyPlannedDirectionHasAFrame) {
  Scenario s = defaultScenario(sourceDir() / "resources");
  s.direction = -Eigen::Vector3d::UnitX();  // straight down, posterior: the usual "cube up" reference is the axis
  s.drill.final_angle_deg = 0;
  OperatingRoom room(s);
  const Truth truth = room.truth(s.drill.start_s + s.drill.approach_s + 0.5);
  const geometry::Rigid3 femur_from_drill = truth.world_from_femur.inverse() * truth.world_from_drill;
  EXPECT_NEAR(femur_from_drill.rotate(Eigen::Vector3d::UnitZ()).dot(s.direction), 1, 1e-4);
}

TEST(OperatingRoom, TheHeadsetGlancesAtMarker2ThenWatchesTheSurgicalSite) {
  Scenario s = defaultScenario(sourceDir() / "resources");
  s.headset.glance_marker2_s = 2.0;
  OperatingRoom room(s);
  auto offAxisDeg = [](const geometry::Rigid3& world_from_camera, const Eigen::Vector3d& p_world) {
    const Eigen::Vector3d p = world_from_camera.inverse() * p_world;
    return std::atan2(std::hypot(p.x(), p.y()), p.z()) * 180 / 3.14159265358979;
  };
  const Truth glance = room.truth(1.0), after = room.truth(3.5);
  EXPECT_LT(offAxisDeg(glance.world_from_tof, glance.world_from_marker2.translation()), 0.01);
  EXPECT_GT(offAxisDeg(after.world_from_tof, after.world_from_marker2.translation()), 15);
  const Eigen::Vector3d target = after.world_from_ir_target.begin()->second.translation();
  EXPECT_LT(offAxisDeg(after.world_from_tof, target), 15);
  EXPECT_LT(offAxisDeg(after.world_from_pv, after.world_from_femur * s.entry_mm), 20);
  // The headset's sensors keep their calibrated offsets as it turns.
  for (const Truth* t : {&glance, &after}) {
    EXPECT_TRUE((t->world_from_holo * room.trueCalibration().holo_from_tof).isApprox(t->world_from_tof, 1e-12, 1e-9));
    EXPECT_TRUE((t->world_from_holo * room.trueCalibration().holo_from_pv).isApprox(t->world_from_pv, 1e-12, 1e-9));
  }
  EXPECT_TRUE((glance.world_from_base * room.trueCalibration().base_from_marker2).isApprox(glance.world_from_marker2, 1e-12, 1e-9));
}

TEST(OperatingRoom, TheRobotReportsTheFlangeThatHoldsTheCamera) {
  const Scenario s = defaultScenario(sourceDir() / "resources");
  OperatingRoom room(s);
  const sensors::RobotState state = room.renderRobot(25);
  EXPECT_EQ(state.header.device_time_ns, 500'000'000);  // 50 Hz
  const Truth truth = room.truth(0.5);
  EXPECT_TRUE((truth.world_from_base * state.base_from_ee * s.robot.ee_from_cam).isApprox(truth.world_from_cam, 1e-12, 1e-9));
  // Reachable by a 0.82 m arm: the flange within reach of the shoulder (360 mm above the base).
  const Eigen::Vector3d shoulder_to_flange = state.base_from_ee.translation() - Eigen::Vector3d(0, 0, 360);
  EXPECT_LT(shoulder_to_flange.norm(), 800);
}

TEST(Scenario, NewSectionsParseAndTheirBadFieldsAreNamed) {
  TempDir dir;
  writeFile(dir / "s.json", R"({"version": 1,
      "color_camera": {"samples_per_pixel": 8, "noise": 1.0},
      "pv_camera": {"enabled": false},
      "drill": {"start_s": 2, "approach_s": 5, "final_offset_mm": 4.0},
      "occluders": [{"kind": "instrument", "start_s": 1, "duration_s": 2}],
      "marker1": {"removed_s": 6},
      "headset": {"glance_marker2_s": 1.5},
      "robot": {"rate_hz": 100},
      "tof": {"rate_hz": 23},
      "rig_calibration": "rig.json"})");
  writeFile(dir / "rig.json", "{}");
  const LoadedScenario loaded = loadScenario(dir / "s.json", sourceDir() / "resources");
  EXPECT_TRUE(loaded.warnings.empty()) << loaded.warnings.front();
  const Scenario& s = loaded.scenario;
  EXPECT_EQ(s.color_camera.samples_per_pixel, 8);
  EXPECT_FALSE(s.pv_camera.enabled);
  EXPECT_EQ(s.drill.final_offset_mm, 4.0);
  ASSERT_EQ(s.occluders.size(), 1u);
  EXPECT_EQ(s.occluders[0].kind, "instrument");
  EXPECT_EQ(s.marker1.removed_s, 6);
  EXPECT_EQ(s.headset.glance_marker2_s, 1.5);
  EXPECT_EQ(s.robot.rate_hz, 100);
  EXPECT_EQ(s.tof.rate_hz, 23);
  OperatingRoom room(s);
  EXPECT_TRUE(room.truth(5).marker1_present);
  EXPECT_FALSE(room.truth(6).marker1_present);
  EXPECT_DOUBLE_EQ(room.tofRateHz(), 23);
  EXPECT_EQ(s.rig_calibration, dir / "rig.json");

  struct Bad {
    const char* json;
    const char* field;
  };
  for (const Bad& bad : {Bad{R"({"version": 1, "occluders": [{"kind": "foot"}]})", "occluders[0].kind"},
                         Bad{R"({"version": 1, "color_camera": {"samples_per_pixel": 17}})", "color_camera.samples_per_pixel"},
                         Bad{R"({"version": 1, "pv_camera": {"width": 10.5}})", "pv_camera.width"},
                         Bad{R"({"version": 1, "drill": {"plan": "nope.json"}})", "drill.plan"},
                         Bad{R"({"version": 1, "drill": {"start_angle_deg": 120}})", "drill.start_angle_deg"},
                         Bad{R"({"version": 1, "marker2": {"definition": "nope.json"}})", "marker2.definition"},
                         Bad{R"({"version": 1, "robot": {"ee_from_cam": [1, 0, 0]}})", "robot.ee_from_cam"},
                         Bad{R"({"version": 1, "rig_calibration": "nope.json"})", "rig_calibration"},
                         Bad{R"({"version": 1, "headset": {"watch_drill_preparation": true}})", "headset.watch_drill_preparation"},
                         Bad{R"({"version": 1, "headset": {"glance_marker2_s": 2, "watch_drill_preparation": true},
                                 "drill": {"prepare_s": 1, "pivot_s": 2, "start_s": 5}})", "headset.watch_drill_preparation"}}) {
    writeFile(dir / "bad.json", bad.json);
    try {
      loadScenario(dir / "bad.json", sourceDir() / "resources");
      ADD_FAILURE() << bad.json;
    } catch (const FormatError& e) {
      EXPECT_EQ(e.field(), bad.field) << e.what();
    }
  }
  // A target placed twice over (a position and a whole pose) is refused, naming the pose.
  writeFile(dir / "twice.json", R"({"version": 1, "ir_targets": [{"definition": ")" +
                                    (sourceDir() / "resources/tools/ir_target_femur.json").string() +
                                    R"(", "position_mm": [0, 0, 0], "parent_from_target": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}]})");
  try {
    loadScenario(dir / "twice.json", sourceDir() / "resources");
    ADD_FAILURE() << "a target placed twice over was read";
  } catch (const FormatError& e) {
    EXPECT_EQ(e.field(), "ir_targets[0].parent_from_target") << e.what();
  }
}

// headset.watch_drill_preparation: while the drill is pivoted and spun the headset looks at its marker, then turns
// back to where it looks without the key.
TEST(OperatingRoom, TheHeadsetWatchesTheDrillsPreparationThenTheSite) {
  Scenario s = loadScenario(sourceDir() / "resources/scenarios/navigate-cube.json", sourceDir() / "resources").scenario;
  const OperatingRoom plain(s);
  s.headset.watch_drill_preparation = true;
  const OperatingRoom watching(s);
  auto offAxisDeg = [](const Truth& t) {
    const Eigen::Vector3d cube = t.world_from_tof.inverse() * t.world_from_cube.translation();
    return std::atan2(cube.head<2>().norm(), cube.z()) * 180 / M_PI;
  };
  const double during = s.drill.prepare_s + 1, after = s.drill.preparationEnd_s() + s.headset.turn_s + 0.1;
  std::printf("the cube %.1f deg off the ToF's axis while watched, %.1f deg without the key\n", offAxisDeg(watching.truth(during)),
              offAxisDeg(plain.truth(during)));
  EXPECT_LT(offAxisDeg(watching.truth(during)), 8);
  EXPECT_GT(offAxisDeg(plain.truth(during)), 15);
  EXPECT_TRUE(watching.truth(after).world_from_tof.isApprox(plain.truth(after).world_from_tof, 1e-9));
  EXPECT_TRUE(watching.truth(0).world_from_anchor.isApprox(watching.truth(after).world_from_anchor, 1e-9)) << "the anchor stays put";
}

TEST(SimRandom, GaussHasUnitVarianceAndNormalTails) {
  detail::SimRandom rng(42);
  const int n = 2'000'000;
  double sum = 0, sum_sq = 0, sum_4 = 0;
  int beyond2 = 0, beyond3 = 0, beyond4 = 0;
  for (int i = 0; i < n; ++i) {
    const double x = rng.gauss();
    sum += x;
    sum_sq += x * x;
    sum_4 += x * x * x * x;
    beyond2 += std::abs(x) > 2;
    beyond3 += std::abs(x) > 3;
    beyond4 += std::abs(x) > 4;
  }
  EXPECT_NEAR(sum / n, 0, 0.003);
  EXPECT_NEAR(sum_sq / n, 1, 0.004);
  EXPECT_NEAR(sum_4 / n, 3, 0.03);  // kurtosis of a normal
  EXPECT_NEAR(beyond2 / double(n), 0.04550, 0.0005);
  EXPECT_NEAR(beyond3 / double(n), 0.00270, 0.0001);
  EXPECT_NEAR(beyond4 / double(n), 6.33e-5, 1.5e-5);  // the tail beyond the Ziggurat's base layer
  double u_sum = 0;
  for (int i = 0; i < 100000; ++i) {
    const double u = rng.uniform();
    ASSERT_GE(u, 0);
    ASSERT_LT(u, 1);
    u_sum += u;
  }
  EXPECT_NEAR(u_sum / 100000, 0.5, 0.005);
  detail::SimRandom a(7), b(7);
  for (int i = 0; i < 100; ++i) EXPECT_EQ(a.next(), b.next());
}

TEST(IrTarget, ShippedDefinitionsHaveDistinctDistances) {
  for (const char* name : {"ir_target_femur.json", "ir_target_drill.json"}) {
    const model::IrTargetDefinition def = model::loadIrTarget(sourceDir() / "resources/tools" / name);
    EXPECT_EQ(def.spheres_mm.size(), 4u);
    EXPECT_GE(def.minimumDistanceGapMm(), 10.0) << name;
    EXPECT_DOUBLE_EQ(def.sphere_diameter_mm, 11.5);
  }
}

}  // namespace
}  // namespace hipnav::sim
