// Boards located from the robot-held camera's views (marker2 on the base), and the rig calibration file that
// carries the result to the navigation.
#include "navigation/hand_eye_views.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "base/error.h"
#include "navigation/calibration.h"
#include "support/pose_matchers.h"
#include "support/temp_dir.h"

namespace hipnav::navigation {
namespace {

using geometry::Rigid3;

// Views of a board fixed at base_from_marker from flange poses around it, each seen exactly.
std::vector<HandEyeView> exactViews(const Rigid3& base_from_marker, const Rigid3& ee_from_cam, const Rigid3& cam_from_cam_rgb) {
  std::vector<HandEyeView> views;
  for (int i = 0; i < 6; ++i) {
    const Rigid3 base_from_ee = Rigid3::fromAxisAngle({0.1 * i, -0.05 * i, 0.3 * i}, {400.0 + 20 * i, -50.0 * i, 600});
    HandEyeView v;
    v.base_from_ee = base_from_ee;
    v.cam_rgb_from_marker = (base_from_ee * ee_from_cam * cam_from_cam_rgb).inverse() * base_from_marker;
    v.frames = 5;
    views.push_back(v);
  }
  return views;
}

TEST(BoardOnTheBase, IsLocatedThroughTheHandEyeAndPredictsItsError) {
  const Rigid3 base_from_marker = Rigid3::fromAxisAngle({0.2, 0.1, 2.0}, {150, 300, 200});
  const Rigid3 ee_from_cam = Rigid3::fromAxisAngle({0, 0, 0.3}, {0, 65, 90});
  const Rigid3 cam_from_cam_rgb = Rigid3::translation({-25, 0, 0});
  const std::vector<HandEyeView> views = exactViews(base_from_marker, ee_from_cam, cam_from_cam_rgb);
  const BoardOnTheBase b = locateBoardOnTheBase(views, ee_from_cam, cam_from_cam_rgb, {0.3, 0.1});
  EXPECT_THAT(b.base_from_marker, hipnav::testing::PoseNear(base_from_marker, 1e-6, 1e-6));
  EXPECT_EQ(b.views, 6);
  EXPECT_LT(b.spread_mm, 1e-6);
  // The colour camera's mount error dominates: 0.3 mm per axis, and 0.1 degrees over the distance to the board.
  const double expected_mm = std::sqrt(0.1 * 0.1 + 0.3 * 0.3 + std::pow(0.1 * M_PI / 180 * b.distance_mm, 2));
  EXPECT_NEAR(b.predicted.mm, expected_mm, 1e-9);
  EXPECT_NEAR(b.predicted.deg, std::hypot(0.02, 0.1), 1e-9);
  // With a wrong hand-eye calibration the views disagree: refused, naming the likely cause.
  const Rigid3 wrong = ee_from_cam * Rigid3::fromAxisAngle({0, 0.05, 0}, {5, 0, 0});
  try {
    locateBoardOnTheBase(views, wrong, cam_from_cam_rgb, {0.3, 0.1});
    ADD_FAILURE() << "views through another mount's hand-eye were accepted";
  } catch (const InvalidInput& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("not this camera mount's"));
  }
  EXPECT_THROW(locateBoardOnTheBase({views.begin(), views.begin() + 2}, ee_from_cam, cam_from_cam_rgb, {}), InvalidInput);
}

TEST(RigCalibrationUpdate, RoundTripsAppliesAndNamesBadFields) {
  hipnav::testing::TempDir dir;
  RigCalibrationUpdate u;
  u.poses["base_from_marker2"] = Rigid3::fromAxisAngle({0, 0, 1}, {1, 2, 3});
  u.sigma["base_from_marker2"] = {0.8, 0.15};
  u.source["base_from_marker2"] = "calibrate marker2 rec";
  saveRigCalibrationUpdate(u, dir / "rig.json");
  const RigCalibrationUpdate back = loadRigCalibrationUpdate(dir / "rig.json");
  ASSERT_EQ(back.poses.count("base_from_marker2"), 1u);
  EXPECT_THAT(back.poses.at("base_from_marker2"), hipnav::testing::PoseNear(u.poses.at("base_from_marker2"), 1e-9, 1e-9));
  EXPECT_DOUBLE_EQ(back.sigma.at("base_from_marker2").mm, 0.8);
  EXPECT_EQ(back.source.at("base_from_marker2"), "calibrate marker2 rec");
  RigCalibration rig;
  rig.sigma["base_from_marker2"] = {1.5, 0.3};  // the factory's
  rig.sigma["holo_from_pv"] = {2.0, 0.25};
  applyRigCalibrationUpdate(rig, back);
  EXPECT_THAT(rig.base_from_marker2, hipnav::testing::PoseNear(u.poses.at("base_from_marker2"), 1e-9, 1e-9));
  EXPECT_DOUBLE_EQ(rig.sigmaOf("base_from_marker2")->mm, 0.8);
  EXPECT_DOUBLE_EQ(rig.sigmaOf("holo_from_pv")->mm, 2.0);  // untouched
  for (const auto& [json, field] : std::vector<std::pair<std::string, std::string>>{
           {R"({"format": "hipnav-rig-calibration", "version": 1, "base_from_marker_2": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]})", "base_from_marker_2"},
           {R"({"format": "hipnav-rig-calibration", "version": 2, "base_from_marker2": []})", "version"},
           {R"({"format": "hipnav-rig-calibration", "version": 1})", "no rig transform"},
           {R"({"format": "hipnav-drill", "version": 1})", "format"}}) {
    hipnav::testing::writeFile(dir / "bad.json", json);
    try {
      loadRigCalibrationUpdate(dir / "bad.json");
      ADD_FAILURE() << json;
    } catch (const FormatError& e) {
      EXPECT_THAT(e.what(), ::testing::HasSubstr(field)) << json;
      EXPECT_THAT(e.what(), ::testing::HasSubstr("bad.json"));
    }
  }
}

}  // namespace
}  // namespace hipnav::navigation
