// Calibration files and the head pose history.
#include "navigation/calibration.h"

#include <gtest/gtest.h>

#include <fstream>
#include <set>
#include <nlohmann/json.hpp>

#include "base/error.h"
#include "geometry/pose_json.h"
#include "navigation/head_pose.h"
#include "support/pose_matchers.h"
#include "support/temp_dir.h"

namespace hipnav::navigation {
namespace {

using geometry::Rigid3;
using hipnav::testing::PoseNear;
using hipnav::testing::TempDir;
using hipnav::testing::writeFile;

TEST(DrillCalibration, RoundTripsAndNamesBadFields) {
  TempDir dir;
  DrillCalibration c;
  c.marker = "cube";
  c.marker_from_drill = Rigid3::translation({1, 2, 3}) * Rigid3::fromAxisAngle({0.1, 0.2, 0.3});
  c.pivot_rms_mm = 0.4;
  c.pivot_poses = 120;
  c.recording = "rec";
  EXPECT_THROW(saveDrillCalibration(c, dir / "drill.json"), InvalidInput);  // without the marker's geometry
  const model::MarkerDefinition cube = model::loadMarker(hipnav::testing::sourceDir() / "resources/tools/drill_cube.json");
  c.marker_geometry = markerGeometry(cube);
  saveDrillCalibration(c, dir / "drill.json");
  const DrillCalibration back = loadDrillCalibration(dir / "drill.json");
  EXPECT_EQ(back.marker, "cube");
  EXPECT_THAT(back.marker_from_drill, PoseNear(c.marker_from_drill, 1e-12, 1e-12));
  EXPECT_EQ(back.pivot_poses, 120);
  EXPECT_DOUBLE_EQ(back.pivot_rms_mm, 0.4);
  ASSERT_TRUE(back.marker_geometry);
  EXPECT_FALSE(geometryMismatch(*back.marker_geometry, markerGeometry(cube))) << "the cube's tags, read back";
  EXPECT_EQ(back.marker_geometry->points_mm.size(), 4 * cube.tags.size());

  struct Bad {
    const char* json;
    const char* field;
  };
  for (const Bad& bad : {Bad{R"({"version": 3, "marker": "cube", "marker_from_drill": []})", "version"},
                         Bad{R"({"version": 2, "marker": "cube", "marker_from_drill": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]})", "marker_geometry"},
                         Bad{R"({"version": 2, "marker": "cube", "marker_geometry": {"kind": "tags", "tag_ids": [1], "points_mm": [[0, 0, 0]]}})", "points_mm"},
                         Bad{R"({"version": 2, "marker": "cube", "marker_geometry": {"kind": "blob", "points_mm": [[0, 0, 0]]}})", "kind"},
                         Bad{R"({"version": 1, "marker": "", "marker_from_drill": []})", "marker"},
                         Bad{R"({"version": 1, "marker": "cube", "marker_from_drill": [1, 2, 3]})", "marker_from_drill"},
                         Bad{R"({"version": 1, "marker_from_drill": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]})", "marker"}}) {
    writeFile(dir / "bad.json", bad.json);
    try {
      loadDrillCalibration(dir / "bad.json");
      ADD_FAILURE() << bad.json;
    } catch (const FormatError& e) {
      EXPECT_NE(std::string(e.what()).find(bad.field), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("bad.json"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(loadDrillCalibration(dir / "missing.json"), FileError);
}

// A calibration's sigma about a point and against another transform survives the file, and a bad one is named.
TEST(RigCalibration, TheFileKeepsASigmaAboutAPointRelativeToAnotherTransform) {
  TempDir dir;
  RigCalibrationUpdate u;
  u.poses["holo_from_pv"] = Rigid3::translation({16, -20, 10});
  u.sigma["holo_from_pv"] = geometry::CalibrationSigma(0.2, 0.08, Eigen::Vector3d(-10, 5, 670), "holo_from_tof");
  saveRigCalibrationUpdate(u, dir / "rig.json");
  const RigCalibrationUpdate back = loadRigCalibrationUpdate(dir / "rig.json");
  const geometry::CalibrationSigma& s = back.sigma.at("holo_from_pv");
  EXPECT_DOUBLE_EQ(s.mm, 0.2);
  EXPECT_TRUE(s.about_mm.isApprox(Eigen::Vector3d(-10, 5, 670)));
  EXPECT_EQ(s.relative_to, "holo_from_tof");
  nlohmann::json j;
  std::ifstream(dir / "rig.json") >> j;
  j["sigma"]["holo_from_pv"]["relative_to"] = "holo_from_nowhere";
  std::ofstream(dir / "bad.json") << j.dump();
  try {
    loadRigCalibrationUpdate(dir / "bad.json");
    ADD_FAILURE() << "an unknown relative_to was read";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("relative_to"), std::string::npos) << e.what();
  }
}

TEST(RigCalibration, ReadsTheRecordingMetadata) {
  const Rigid3 pose = Rigid3::translation({5, 6, 7});
  nlohmann::json calibration;
  for (const char* key : {"holo_from_tof", "holo_from_pv", "holo_from_stereo_left", "cam_from_cam_rgb", "base_from_marker2"})
    calibration[key] = geometry::rowMajorJson(pose);
  const RigCalibration rig = rigCalibrationFromMetadata(nlohmann::json{{"calibration", calibration}}.dump(), "rec");
  EXPECT_THAT(rig.holo_from_pv, PoseNear(pose, 1e-12, 1e-12));
  EXPECT_FALSE(rig.ee_from_cam);
  EXPECT_THROW(rigCalibrationFromMetadata("{}", "rec"), FormatError);
  EXPECT_THROW(rigCalibrationFromMetadata("not json", "rec"), FormatError);
  EXPECT_TRUE(rig.missing.empty());
}

// A headset capture knows its own sensors only: the others are missing, said so by whatever needs them, left out
// when written, and given back by a lab's file.
TEST(RigCalibration, ATransformTheSourceDoesNotGiveIsMissingAndNamedWhereNeeded) {
  const nlohmann::json calibration = {{"holo_from_tof", geometry::rowMajorJson(Rigid3::translation({1, 2, 3}))}};
  RigCalibration rig = rigCalibrationFromMetadata(nlohmann::json{{"calibration", calibration}}.dump(), "rec");
  EXPECT_EQ(rig.missing, (std::set<std::string>{"holo_from_pv", "holo_from_stereo_left", "cam_from_cam_rgb", "base_from_marker2"}));
  EXPECT_NO_THROW(requireRigFields(rig, {"holo_from_tof"}, "navigation"));
  try {
    requireRigFields(rig, {"holo_from_tof", "holo_from_pv", "cam_from_cam_rgb"}, "navigation");
    ADD_FAILURE();
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("navigation needs the rig's holo_from_pv, cam_from_cam_rgb, which its calibration does not give"),
              std::string::npos) << e.what();
  }
  EXPECT_EQ(rigCalibrationJson(rig), calibration);
  RigCalibrationUpdate lab;
  lab.poses["holo_from_pv"] = Rigid3::translation({4, 5, 6});
  applyRigCalibrationUpdate(rig, lab);
  EXPECT_FALSE(rig.missing.count("holo_from_pv"));
  EXPECT_NO_THROW(requireRigFields(rig, {"holo_from_pv"}, "navigation"));
}

TEST(HeadPoseHistory, InterpolatesBetweenSamplesAndNeverExtrapolates) {
  HeadPoseHistory h(1'000'000'000, 50'000'000);
  EXPECT_FALSE(h.at(0));
  const Rigid3 a = Rigid3::translation({0, 0, 0}), b = Rigid3::translation({10, 0, 0});
  EXPECT_TRUE(h.add(0, a));
  EXPECT_TRUE(h.add(20'000'000, b));
  EXPECT_FALSE(h.add(20'000'000, b));  // repeated
  EXPECT_FALSE(h.add(10'000'000, b));  // older
  ASSERT_TRUE(h.at(5'000'000));
  EXPECT_NEAR(h.at(5'000'000)->translation().x(), 2.5, 1e-9);
  EXPECT_NEAR(h.at(20'000'000)->translation().x(), 10, 1e-12);
  EXPECT_TRUE(h.at(24'000'000));   // within 5 ms of the last: the last
  EXPECT_FALSE(h.at(26'000'000));  // further: unknown, not extrapolated
  EXPECT_FALSE(h.at(-6'000'000));
  EXPECT_TRUE(h.add(100'000'000, a));  // 80 ms after the last: too far apart to interpolate
  EXPECT_FALSE(h.at(60'000'000));
  EXPECT_EQ(*h.latest(), 100'000'000);
}

}  // namespace
}  // namespace hipnav::navigation
