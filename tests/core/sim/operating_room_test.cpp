// The simulator's sensor models checked against their own geometry, and determinism by seed.
#include "sim/operating_room.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "base/error.h"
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
  s.seed = 2;
  OperatingRoom c(s);
  EXPECT_NE(c.renderTof(7).depth_mm, a7.depth_mm);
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
