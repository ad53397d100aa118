// hipnav-cli calibrate hand-eye: simulate pairs, calibrate them (text, JSON, calibration file), refuse degenerate
// motion and bad files with exit code 2.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "geometry/rigid3.h"
#include "support/cli_run.h"
#include "support/temp_dir.h"

namespace hipnav {
namespace {

using testing::cli;

nlohmann::json readJson(const std::filesystem::path& file) {
  std::ifstream in(file);
  return nlohmann::json::parse(in);
}

TEST(CalibrateHandEye, SimulateThenCalibrate) {
  testing::TempDir dir;
  const std::string pairs = (dir / "pairs.json").string();
  const auto sim = cli("calibrate hand-eye --simulate 30 --seed 3 --out " + pairs);
  ASSERT_EQ(sim.exit_code, 0) << sim.output;
  EXPECT_THAT(sim.output, ::testing::HasSubstr("Simulated 30 hand-eye pairs"));
  const nlohmann::json file = readJson(pairs);
  EXPECT_EQ(file["format"], "hipnav-hand-eye-pairs");
  EXPECT_EQ(file["version"], 1);
  EXPECT_EQ(file["pairs"].size(), 30u);

  const std::string out = (dir / "hand_eye.json").string();
  const auto run = cli("calibrate hand-eye " + pairs + " --out " + out + " --json");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const nlohmann::json j = nlohmann::json::parse(run.output);
  EXPECT_EQ(j["pairs"], 30);
  EXPECT_EQ(j["refined"], true);
  EXPECT_LT(j["truth_error_mm"].get<double>(), 1.0);
  EXPECT_LT(j["truth_error_deg"].get<double>(), 0.5);
  EXPECT_GT(j["rms_mm"].get<double>(), 0.1);
  EXPECT_EQ(j["residual_mm"].size(), 30u);
  EXPECT_EQ(j["methods"].size(), 5u);
  const nlohmann::json calibration = readJson(out);
  EXPECT_EQ(calibration["format"], "hipnav-hand-eye-calibration");
  EXPECT_EQ(calibration["ee_from_cam"], j["ee_from_cam"]);

  const auto text = cli("calibrate hand-eye " + pairs + " --method park --no-refine");
  ASSERT_EQ(text.exit_code, 0) << text.output;
  EXPECT_THAT(text.output, ::testing::HasSubstr("method                  park\n"));
  EXPECT_THAT(text.output, ::testing::HasSubstr("against the file's truth"));
}

TEST(CalibrateHandEye, DegenerateMotionAndBadInputAreRefused) {
  testing::TempDir dir;
  // Six flange poses that only translate.
  nlohmann::json pairs = nlohmann::json::array();
  for (int i = 0; i < 6; ++i)
    pairs.push_back({{"base_from_ee", {1, 0, 0, 600 + 10 * i, 0, 1, 0, 20 * i, 0, 0, 1, 500, 0, 0, 0, 1}},
                     {"cam_from_marker", {1, 0, 0, -10 * i, 0, 1, 0, -20 * i, 0, 0, 1, 400, 0, 0, 0, 1}}});
  testing::writeFile(dir / "flat.json", nlohmann::json{{"format", "hipnav-hand-eye-pairs"}, {"version", 1}, {"pairs", pairs}}.dump());
  const auto flat = cli("calibrate hand-eye " + (dir / "flat.json").string());
  EXPECT_EQ(flat.exit_code, 2);
  EXPECT_THAT(flat.output, ::testing::HasSubstr("degenerate motion"));
  EXPECT_THAT(flat.output, ::testing::HasSubstr("flat.json"));

  testing::writeFile(dir / "v2.json", R"({"format": "hipnav-hand-eye-pairs", "version": 2, "pairs": []})");
  const auto v2 = cli("calibrate hand-eye " + (dir / "v2.json").string());
  EXPECT_EQ(v2.exit_code, 2);
  EXPECT_THAT(v2.output, ::testing::HasSubstr("unsupported version 2"));

  const auto none = cli("calibrate hand-eye");
  EXPECT_EQ(none.exit_code, 2);
  EXPECT_THAT(none.output, ::testing::HasSubstr("--simulate N is required"));
  const auto no_out = cli("calibrate hand-eye --simulate 5");
  EXPECT_EQ(no_out.exit_code, 2);
  EXPECT_THAT(no_out.output, ::testing::HasSubstr("--out"));
}

// The hand-eye calibration as a lab does it: the arm holds the camera still at views of marker1 on the table
// (hand-eye-views.json), the colour camera's detections of the board give the pairs. Against the simulator's true
// camera mount (truth.jsonl, never read by the calibration), with the rig's calibration errors on.
TEST(CalibrateHandEye, FromTheColourCamerasViewsOfTheBoard) {
  testing::TempDir dir;
  nlohmann::json scenario = readJson(testing::sourceDir() / "resources/scenarios/hand-eye-views.json");
  scenario["calibration_errors"] = {{"scale", 1.0}, {"seed", 77}};
  testing::writeFile(dir / "views.json", scenario.dump());
  const std::string rec = (dir / "rec").string();
  ASSERT_EQ(cli("sim " + (dir / "views.json").string() + " --out " + rec).exit_code, 0);
  const std::string out = (dir / "hand_eye.json").string();
  const auto run = cli("calibrate hand-eye " + rec + " --views --out " + out + " --json");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const nlohmann::json j = nlohmann::json::parse(run.output);
  EXPECT_GE(j["views"].get<int>(), 10) << "every view (and the start view, before and after)";
  const double error_mm = j["truth_error_mm"].get<double>(), error_deg = j["truth_error_deg"].get<double>();
  const double predicted_mm = j["predicted_mm"].get<double>(), predicted_deg = j["predicted_deg"].get<double>();
  EXPECT_LT(error_mm, 3 * predicted_mm) << "the predicted error (1 sigma) covers the true one";
  EXPECT_LT(error_deg, 3 * predicted_deg);
  // Its error is the factory's cam_from_cam_rgb error and little more: the board's poses reach the depth camera's
  // frame through the published transform, so the fit finds ee_from_cam * cam_from_cam_rgb * published^-1. That from
  // the truth (true mount and colour camera from truth.jsonl) against the fit; what is left is the procedure's own.
  nlohmann::json truth_line;
  {
    std::ifstream in(rec + "/truth.jsonl");
    std::string line;
    ASSERT_TRUE(std::getline(in, line));
    truth_line = nlohmann::json::parse(line);
  }
  auto pose = [](const nlohmann::json& m) {
    std::array<double, 16> a{};
    for (int i = 0; i < 16; ++i) a[static_cast<size_t>(i)] = m[static_cast<size_t>(i)].get<double>();
    return geometry::Rigid3::fromRowMajor(a, 1e-4);
  };
  const geometry::Rigid3 world_from_cam = pose(truth_line["world_from_cam"]);
  const geometry::Rigid3 expected = pose(truth_line["world_from_ee"]).inverse() * world_from_cam *
                                    (world_from_cam.inverse() * pose(truth_line["world_from_cam_rgb"])) * pose(j["cam_from_cam_rgb"]).inverse();
  const geometry::Rigid3 fitted = pose(j["ee_from_cam"]);
  const double own_mm = geometry::translationDistance(fitted, expected), own_deg = geometry::rotationDistance(fitted, expected) * 180 / M_PI;
  EXPECT_LT(own_mm, 0.6);
  EXPECT_LT(own_deg, 0.1);
  RecordProperty("procedure_error_mm", std::to_string(own_mm));
  std::cout << "the procedure's own error (beyond the factory's cam_from_cam_rgb): " << own_mm << " mm, " << own_deg << " deg\n";
  EXPECT_LT(j["rms_mm"].get<double>(), 1.0);
  const nlohmann::json file = readJson(out);
  EXPECT_DOUBLE_EQ(file["predicted_error"]["mm"].get<double>(), predicted_mm);
  std::cout << "hand-eye from " << j["views"] << " views: " << error_mm << " mm, " << error_deg << " deg from the truth (predicted "
            << predicted_mm << " mm, " << predicted_deg << " deg)\n";

  // Then marker2 on the robot's base, from the same camera's views of it through that hand-eye calibration (the
  // same rig: the same factory errors).
  nlohmann::json views2 = readJson(testing::sourceDir() / "resources/scenarios/marker2-views.json");
  views2["calibration_errors"] = scenario["calibration_errors"];
  testing::writeFile(dir / "views2.json", views2.dump());
  const std::string rec2 = (dir / "rec2").string(), rig = (dir / "rig.json").string();
  ASSERT_EQ(cli("sim " + (dir / "views2.json").string() + " --out " + rec2).exit_code, 0);
  const auto m2 = cli("calibrate marker2 " + rec2 + " --hand-eye " + out + " --out " + rig + " --json");
  ASSERT_EQ(m2.exit_code, 0) << m2.output;
  const nlohmann::json k = nlohmann::json::parse(m2.output);
  const double m2_mm = k["truth_error_mm"].get<double>(), m2_deg = k["truth_error_deg"].get<double>();
  EXPECT_LT(m2_mm, 3 * k["predicted_mm"].get<double>());
  EXPECT_LT(m2_deg, 3 * k["predicted_deg"].get<double>());
  EXPECT_LT(m2_mm, 2.0);
  EXPECT_LT(m2_deg, 0.5);
  EXPECT_EQ(readJson(rig)["format"], "hipnav-rig-calibration");
  std::cout << "marker2 from " << k["views"] << " views: " << m2_mm << " mm, " << m2_deg << " deg from the truth (predicted "
            << k["predicted_mm"] << " mm, " << k["predicted_deg"] << " deg)\n";
  const auto no_hand_eye = cli("calibrate marker2 " + rec2 + " --out " + rig);
  EXPECT_EQ(no_hand_eye.exit_code, 2);
  EXPECT_THAT(no_hand_eye.output, ::testing::HasSubstr("--hand-eye"));
  // A recording without the arm's views cannot calibrate, and says why.
  const std::string still = (dir / "still").string();
  scenario["robot"]["hand_eye_views"]["count"] = 3;
  scenario["robot"]["hand_eye_views"]["start_s"] = 100;  // after the end: the arm never moves
  scenario["duration_s"] = 2;
  testing::writeFile(dir / "still.json", scenario.dump());
  ASSERT_EQ(cli("sim " + (dir / "still.json").string() + " --out " + still).exit_code, 0);
  const auto refused = cli("calibrate hand-eye " + still + " --views");
  EXPECT_EQ(refused.exit_code, 2) << refused.output;
  EXPECT_THAT(refused.output, ::testing::HasSubstr("cannot calibrate"));
}

// 'Author + Obstacle' end to end: the simulated arm moves the camera around the hand; `register --hand-eye`
// follows the camera's motion from the robot stream and tracks through it, within 2 mm of the truth; without the
// hand-eye calibration the same recording loses the femur while the camera moves.
// The depth camera's colour camera calibrated against its depth sensor from the arm's tilted views of marker1
// (depth-colour-views.json, the default rig's factory errors): the rotation, which the femur's 700 mm turn into
// millimetres, to a small fraction of the factory's; the hand-eye through it then lands on the true mount.
TEST(CalibrateDepthColour, FromPlaneViewsOfTheBoard) {
  testing::TempDir dir;
  const std::string rec = (dir / "rec").string(), rig = (dir / "rig.json").string();
  ASSERT_EQ(cli("sim " + (testing::sourceDir() / "resources/scenarios/depth-colour-views.json").string() + " --out " + rec).exit_code, 0);
  const auto run = cli("calibrate depth-colour " + rec + " --out " + rig + " --json");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const nlohmann::json j = nlohmann::json::parse(run.output);
  const double error_mm = j["truth_error_mm"].get<double>(), error_deg = j["truth_error_deg"].get<double>();
  std::cout << "depth-colour from " << j["views"] << " views: " << error_mm << " mm, " << error_deg << " deg from the truth (factory "
            << j["factory_error_mm"] << " mm, " << j["factory_error_deg"] << " deg; predicted " << j["predicted_mm"] << " mm, "
            << j["predicted_deg"] << " deg)\n";
  EXPECT_GE(j["views"].get<int>(), 10);
  EXPECT_LT(error_deg, 0.05) << "0.05 deg is 0.6 mm at the femur";
  EXPECT_LT(error_deg, j["factory_error_deg"].get<double>() / 10);
  EXPECT_LT(error_mm, 1.0);
  EXPECT_LT(error_mm, 3 * std::sqrt(3.0) * j["predicted_mm"].get<double>()) << "the predicted error (1 sigma per axis) covers it";
  EXPECT_LT(error_deg, 3 * std::sqrt(3.0) * j["predicted_deg"].get<double>());
  const nlohmann::json file = readJson(rig);
  EXPECT_EQ(file["format"], "hipnav-rig-calibration");
  EXPECT_EQ(file["cam_from_cam_rgb"], j["cam_from_cam_rgb"]);
  EXPECT_DOUBLE_EQ(file["sigma"]["cam_from_cam_rgb"]["deg"].get<double>(), j["predicted_deg"].get<double>());

  // The hand-eye of the same mount through it: ee_from_cam (the depth camera) against the truth, within the
  // procedures' errors, where the factory's transform leaves it off by that transform's error.
  const std::string views = (dir / "views").string();
  ASSERT_EQ(cli("sim " + (testing::sourceDir() / "resources/scenarios/hand-eye-views.json").string() + " --out " + views).exit_code, 0);
  const auto factory = nlohmann::json::parse(cli("calibrate hand-eye " + views + " --views --json").output);
  const auto lab = nlohmann::json::parse(cli("calibrate hand-eye " + views + " --views --rig-calibration " + rig + " --json").output);
  std::cout << "hand-eye: " << factory["truth_error_mm"] << " mm, " << factory["truth_error_deg"] << " deg through the factory's, "
            << lab["truth_error_mm"] << " mm, " << lab["truth_error_deg"] << " deg through the calibrated\n";
  EXPECT_LT(lab["truth_error_deg"].get<double>(), 0.05);
  EXPECT_LT(lab["truth_error_mm"].get<double>(), 1.0);
  EXPECT_GT(factory["truth_error_deg"].get<double>(), 0.3);

  // No depth in the recording, or views whose board normals hardly differ: refused with the reason.
  auto refused = cli("calibrate depth-colour " + views + " --out " + (dir / "x.json").string());
  EXPECT_EQ(refused.exit_code, 2);
  EXPECT_THAT(refused.output, ::testing::HasSubstr("no depth frames"));
  nlohmann::json flat = readJson(testing::sourceDir() / "resources/scenarios/depth-colour-views.json");
  flat["duration_s"] = 12;
  flat["robot"]["hand_eye_views"].update({{"count", 5}, {"cone_deg", 2}, {"roll_deg", 5}});
  testing::writeFile(dir / "flat.json", flat.dump());
  ASSERT_EQ(cli("sim " + (dir / "flat.json").string() + " --out " + (dir / "flat").string()).exit_code, 0);
  refused = cli("calibrate depth-colour " + (dir / "flat").string() + " --out " + (dir / "x.json").string());
  EXPECT_EQ(refused.exit_code, 2);
  EXPECT_THAT(refused.output, ::testing::HasSubstr("normals spread"));
  EXPECT_FALSE(std::filesystem::exists(dir / "x.json"));
}

TEST(RegisterWithTheArm, TracksThroughTheCameraMotion) {
  testing::TempDir dir;
  const std::string rec = (dir / "rec").string();
  const auto sim = cli("sim " + std::string(HIPNAV_SOURCE_DIR) + "/resources/scenarios/register-occluded-robot.json --duration 6.5 --out " + rec);
  ASSERT_EQ(sim.exit_code, 0) << sim.output;
  testing::writeFile(dir / "hand_eye.json", R"({"format": "hipnav-hand-eye-calibration", "version": 1,
    "ee_from_cam": [0, -1, 0, 0,   1, 0, 0, 40,   0, 0, 1, 90,   0, 0, 0, 1]})");  // the scenario's default
  const std::string common = "register " + rec + " --roi 0,0,700,70 --cache " + (dir / "cache").string();
  const auto with = cli(common + " --hand-eye " + (dir / "hand_eye.json").string() + " --out " + (dir / "with.jsonl").string());
  ASSERT_EQ(with.exit_code, 0) << with.output;
  EXPECT_THAT(with.output, ::testing::HasSubstr("pose valid in 195 (100.0 %)")) << with.output;
  double moved_mm = 0;
  std::ifstream lines(dir / "with.jsonl");
  for (std::string line; std::getline(lines, line);) moved_mm += nlohmann::json::parse(line)["camera_moved_mm"].get<double>();
  EXPECT_GT(moved_mm, 100);  // the camera did travel
  const auto eval = cli("reg-eval " + rec + " --poses " + (dir / "with.jsonl").string() + " --json");
  ASSERT_EQ(eval.exit_code, 0) << eval.output;
  const nlohmann::json e = nlohmann::json::parse(eval.output);
  EXPECT_EQ(e["valid_but_wrong"], 0) << eval.output;  // valid poses off by 2 mm or more
  EXPECT_LT(e["translation_error_mm"]["max"].get<double>(), 2.0);

  const auto without = cli(common + " --out " + (dir / "without.jsonl").string());
  ASSERT_EQ(without.exit_code, 0) << without.output;
  EXPECT_THAT(without.output, ::testing::HasSubstr("lost: the pose jumped"));
  EXPECT_THAT(without.output, ::testing::Not(::testing::HasSubstr("(100.0 %)")));
}

}  // namespace
}  // namespace hipnav
