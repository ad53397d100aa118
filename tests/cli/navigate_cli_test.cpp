// hipnav-cli calibrate drill, navigate and nav-eval end to end on simulated sessions: the drill calibrated from
// its pivot and spin, the femur's IR target registered by touching fiducials, and the guidance compared with the
// truth (the issue's target: the states agree wherever the true error is more than 0.5 mm / 0.5 deg from its
// threshold).
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>

#include "support/cli_run.h"
#include "support/temp_dir.h"

namespace hipnav {
namespace {

using hipnav::testing::sourceDir;
using hipnav::testing::TempDir;
using hipnav::testing::writeFile;
using ::testing::HasSubstr;

using hipnav::testing::cli;
using hipnav::testing::CliRun;

// The lab's rig calibration of the default rig (calibrate marker2, pv against the stereo pair): what a lab
// navigates with over the recording's factory calibration.
std::string labRig() { return " --rig-calibration " + (sourceDir() / "resources/rig/lab-stereo.json").string(); }

// Simulates `scenario` (a file, or a name in resources/scenarios), calibrates the drill on its pivot (0.5-4.5 s) and
// spin (4.5-7.5 s), navigates with the lab's rig calibration and evaluates; returns nav-eval's JSON.
nlohmann::json navigateAndEvaluate(const TempDir& dir, const std::filesystem::path& scenario, const std::string& drill_args,
                                   const std::string& sensor, const std::string& rig = labRig()) {
  const std::string rec = (dir / "rec").string();
  const std::filesystem::path scenario_file = scenario.is_absolute() ? scenario : sourceDir() / "resources/scenarios" / scenario;
  const CliRun sim = cli("sim " + scenario_file.string() + " --out " + rec);
  EXPECT_EQ(sim.exit_code, 0) << sim.output;
  const CliRun calibrate = cli("calibrate drill " + rec + " " + drill_args + " --sensor " + sensor +
                               " --pivot-s 0.5:4.5 --spin-s 4.5:7.5 --out " + (dir / "drill.json").string() + " --json");
  EXPECT_EQ(calibrate.exit_code, 0) << calibrate.output;
  const CliRun navigate = cli("navigate " + rec + " " + drill_args + " --sensor " + sensor + " --drill-calibration " +
                              (dir / "drill.json").string() + rig + " --touch F01,F06,F09,F03 --out " + (dir / "guidance.jsonl").string());
  EXPECT_EQ(navigate.exit_code, 0) << navigate.output;
  EXPECT_THAT(navigate.output, HasSubstr("femur registered to its IR target"));
  const CliRun eval = cli("nav-eval " + rec + " --guidance " + (dir / "guidance.jsonl").string() + " --json");
  EXPECT_EQ(eval.exit_code, 0) << eval.output;
  return nlohmann::json::parse(eval.output, nullptr, false);
}

// `tracked_share`: of the navigating frames, the share tracked (the rest over the plan's tracking budget).
void expectTheTarget(const nlohmann::json& e, double tracked_share = 0.95) {
  ASSERT_TRUE(e.is_object()) << e.dump();
  EXPECT_GT(e["navigating_frames"].get<int>(), 400);
  EXPECT_GT(e["tracked_frames"].get<int>(), tracked_share * e["navigating_frames"].get<int>());
  EXPECT_GT(e["head_checked"].get<int>(), 0.9 * e["tracked_frames"].get<int>());
  EXPECT_EQ(e["head_agree"], e["head_checked"]);
  EXPECT_EQ(e["shaft_agree"], e["shaft_checked"]);
  // The issue's safety target: never green where the truth is beyond a threshold by more than the margin.
  EXPECT_EQ(e["unsafe_green_head"], 0);
  EXPECT_EQ(e["unsafe_green_shaft"], 0);
  EXPECT_LT(e["position_error_diff_mean_mm"].get<double>(), 0.5);
  EXPECT_LT(e["angle_error_diff_mean_deg"].get<double>(), 0.3);
}

// The drill and the femur carry IR targets seen by the headset's stereo IR pair.
TEST(NavigateCli, IrTargetsOnTheDrillAndTheFemurMeetTheStateTarget) {
  TempDir dir;
  expectTheTarget(navigateAndEvaluate(dir, "navigate-ir.json",
                                      "--drill " + (sourceDir() / "resources/tools/ir_target_drill.json").string(), "stereo"));
  // The guidance lines carry what the issue names.
  std::ifstream in(dir / "guidance.jsonl");
  std::string line, last_navigating;
  while (std::getline(in, line))
    if (line.find("\"navigating\":true") != std::string::npos) last_navigating = line;
  const nlohmann::json j = nlohmann::json::parse(last_navigating);
  for (const char* key : {"t_s", "frame", "stage", "head", "shaft", "position_error_mm", "angle_error_deg", "latency_ms", "predicted_tip_mm",
                          "predicted_axis_deg"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["stage"], 6);
}

// The cube in the pv frames and the femur's target in the AHAT ToF frames (30 and 45 Hz): the guidance at a ToF frame
// uses the drill's pose of the pv frame up to 22 ms before. While the drill swings towards the entry (150 deg/s at
// 16.9 s) it turned 1.5 deg in that time: without its motion in the predicted error the shaft showed green at 1.8 deg
// measured, 3.4 deg true (the frame graph's motion term, geometry/frame_graph.h).
TEST(NavigateCli, TheCubeWithTheFemurInTheAhatTofIsNeverGreenOnADrillPoseTheDrillHasTurnedFrom) {
  TempDir dir;
  nlohmann::json scenario = nlohmann::json::parse(std::ifstream(sourceDir() / "resources/scenarios/navigate-cube.json"));
  scenario["seed"] = 7;
  scenario["tof"] = {{"enabled", true}, {"sensor", "hololens2"}};
  scenario["stereo"] = {{"enabled", false}};
  scenario["rig_calibration"] = (sourceDir() / "resources/rig/lab-tof.json").string();
  writeFile(dir / "cube-ahat.json", scenario.dump());
  const nlohmann::json e = navigateAndEvaluate(dir, dir / "cube-ahat.json", "", "tof",
                                               " --rig-calibration " + (sourceDir() / "resources/rig/lab-tof.json").string());
  ASSERT_TRUE(e.is_object()) << e.dump();
  EXPECT_EQ(e["unsafe_green_head"], 0) << e["unsafe_frames"].dump();
  EXPECT_EQ(e["unsafe_green_shaft"], 0) << e["unsafe_frames"].dump();
  EXPECT_EQ(e["head_agree"], e["head_checked"]);
  EXPECT_EQ(e["shaft_agree"], e["shaft_checked"]);
  EXPECT_GT(e["tracked_frames"].get<int>(), 0.6 * e["navigating_frames"].get<int>());
  // The same transforms (the pv's and the ToF's the recording publishes) with their errors left unstated, as a
  // HoloLens 2 capture leaves them: the factory's (2 mm and 0.25 deg, 1 mm and 0.2 deg), never none. The cube's
  // predicted error at the tip is then over the plan's budget in every frame, and nothing is green.
  nlohmann::json unstated = nlohmann::json::parse(std::ifstream(sourceDir() / "resources/rig/lab-tof.json"));
  unstated.erase("sigma");
  const CliRun info = cli("rec info --json " + (dir / "rec").string());
  unstated["holo_from_tof"] = nlohmann::json::parse(info.output)["metadata"]["calibration"]["holo_from_tof"];
  writeFile(dir / "lab-tof-unstated.json", unstated.dump());
  const CliRun navigate = cli("navigate " + (dir / "rec").string() + " --sensor tof --drill-calibration " + (dir / "drill.json").string() +
                              " --rig-calibration " + (dir / "lab-tof-unstated.json").string() + " --touch F01,F06,F09,F03 --out " +
                              (dir / "unstated.jsonl").string());
  ASSERT_EQ(navigate.exit_code, 0) << navigate.output;
  EXPECT_THAT(navigate.output, HasSubstr("tracked in 0, head and shaft green in 0"));
}

// The seed's drill: the AprilTag cube in the headset's photo-video frames; the femur's IR target in stereo IR.
// While the drill approaches (15.7-21 s) the cube shows the headset one or two of its tags at a slant: the pose's
// predicted error at the tip (6-24 mm) is over the demo plan's 8 mm budget and the arrow is grey; from the hold at
// the entry on, it is tracked.
TEST(NavigateCli, TheAprilTagCubeMeetsTheStateTarget) {
  TempDir dir;
  expectTheTarget(navigateAndEvaluate(dir, "navigate-cube.json", "", "stereo"), 0.65);
  std::ifstream in(dir / "guidance.jsonl");
  int late = 0, late_tracked = 0;
  for (std::string line; std::getline(in, line);) {
    const nlohmann::json j = nlohmann::json::parse(line);
    if (!j["navigating"].get<bool>()) continue;
    const std::string reason = j.value("reason", "");
    EXPECT_TRUE(reason.empty() || reason.find("over the plan's budget") != std::string::npos) << reason;
    if (j["t_s"].get<double>() > 22) ++late, late_tracked += reason.empty();
  }
  EXPECT_GT(late, 200);
  EXPECT_GE(late_tracked, 0.99 * late);
  // The drill calibrated in the session instead, from the recording's spoken pivot, spin and calibrated: its cube
  // found at full resolution while calibrating (at the guidance's decimation 2 its axis came out 1.0 deg off, the
  // arrow's angle error with it, against 0.09 deg).
  const std::string rec = (dir / "rec").string(), guidance = (dir / "in-session.jsonl").string();
  const CliRun navigate = cli("navigate " + rec + " --sensor stereo" + labRig() + " --touch F01,F06,F09,F03 --out " + guidance);
  ASSERT_EQ(navigate.exit_code, 0) << navigate.output;
  EXPECT_THAT(navigate.output, HasSubstr("drill calibrated on 'cube'"));
  const CliRun eval = cli("nav-eval " + rec + " --guidance " + guidance + " --json");
  ASSERT_EQ(eval.exit_code, 0) << eval.output;
  const nlohmann::json e = nlohmann::json::parse(eval.output, nullptr, false);
  expectTheTarget(e, 0.65);
  EXPECT_LT(e["angle_error_diff_mean_deg"].get<double>(), 0.2);
}

// The pv camera refined against the ToF from the drill's cube and IR target (pv-calibration.json: the factory's pv
// extrinsics published with their error), written into a rig calibration file the navigation reads.
TEST(CalibratePvCli, TheCalibrationToolRefinesThePvAgainstTheTof) {
  TempDir dir;
  const std::string rec = (dir / "rec").string(), rig = (dir / "rig.json").string();
  const CliRun sim = cli("sim " + (sourceDir() / "resources/scenarios/pv-calibration.json").string() + " --out " + rec);
  ASSERT_EQ(sim.exit_code, 0) << sim.output;
  const CliRun r = cli("calibrate pv " + rec + " --out " + rig + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json j = nlohmann::json::parse(r.output);
  std::printf("calibrate pv: %d pairs, %.3f mm / %.3f deg from the truth (predicted %.2f mm, %.3f deg), %.3f mm at the tool's distance; "
              "the factory's %.3f mm, %.3f deg\n",
              j["pairs"].get<int>(), j["truth_error_mm"].get<double>(), j["truth_error_deg"].get<double>(), j["predicted_mm"].get<double>(),
              j["predicted_deg"].get<double>(), j["truth_error_at_tool_mm"].get<double>(), j["factory_error_mm"].get<double>(),
              j["factory_error_deg"].get<double>());
  // Where the tool was shown the pv and the ToF agree to tenths of a mm (the factory's: 2-3 mm); the rotation, which
  // carries it elsewhere, to better than half the factory's.
  EXPECT_LT(j["truth_error_at_tool_mm"].get<double>(), 0.5);
  EXPECT_LT(j["truth_error_deg"].get<double>(), j["factory_error_deg"].get<double>() / 2);
  EXPECT_LT(j["truth_error_at_tool_mm"].get<double>(), 3 * std::sqrt(3.0) * j["predicted_mm"].get<double>());
  EXPECT_LT(j["truth_error_deg"].get<double>(), 3 * std::sqrt(3.0) * j["predicted_deg"].get<double>());
  nlohmann::json file;
  std::ifstream(rig) >> file;
  EXPECT_EQ(file["format"], "hipnav-rig-calibration");
  EXPECT_EQ(file["sigma"]["holo_from_pv"]["relative_to"], "holo_from_tof");
  EXPECT_GT(file["sigma"]["holo_from_pv"]["about_mm"][2].get<double>(), 500) << "where the tool was shown";
  // A recording without the tool's pv frames says so.
  const std::string ir = (dir / "ir").string();
  ASSERT_EQ(cli("sim " + (sourceDir() / "resources/scenarios/navigate-ir.json").string() + " --duration 1 --out " + ir).exit_code, 0);
  const CliRun refused = cli("calibrate pv " + ir + " --out " + (dir / "rig2.json").string());
  EXPECT_EQ(refused.exit_code, 2);
  EXPECT_THAT(refused.output, HasSubstr(ir));
}

TEST(NavigateCli, BadInputIsRefusedWithTheReason) {
  TempDir dir;
  const std::string rec = (dir / "rec").string();
  ASSERT_EQ(cli("sim " + (sourceDir() / "resources/scenarios/navigate-ir.json").string() + " --duration 1 --out " + rec).exit_code, 0);
  CliRun r = cli("navigate " + rec + " --drill-calibration " + (dir / "none.json").string() + " --out " + (dir / "g.jsonl").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("none.json"));
  writeFile(dir / "drill.json", R"({"version": 1, "marker": "ir_target_drill", "marker_from_drill": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]})");
  r = cli("navigate " + rec + " --drill-calibration " + (dir / "drill.json").string() + " --out " + (dir / "g.jsonl").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("the drill calibration is for marker 'ir_target_drill'"));
  // For the drill's IR target, but of version 1: it does not say which sphere layout it was made with.
  const std::string ir_drill = (sourceDir() / "resources/tools/ir_target_drill.json").string();
  r = cli("navigate " + rec + " --drill " + ir_drill + " --drill-calibration " + (dir / "drill.json").string() + " --out " + (dir / "g.jsonl").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("version 1 file"));
  writeFile(dir / "drill.json", R"({"version": 2, "marker": "ir_target_drill", "marker_from_drill": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1],
                                    "marker_geometry": {"kind": "ir_target", "points_mm": [[0, 0, 0], [34, 0, 0], [-8, 47, 0], [57, 96, 0]]}})");
  writeFile(dir / "commands.txt", "0.5 register\nsoon next\n");
  r = cli("navigate " + rec + " --drill " + ir_drill + " --drill-calibration " +
          (dir / "drill.json").string() + " --commands " + (dir / "commands.txt").string() + " --out " + (dir / "g.jsonl").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("commands.txt: line 2"));
  r = cli("calibrate drill " + rec + " --pivot-s 4:2 --spin-s 4.5:7.5 --out " + (dir / "d.json").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("--pivot-s"));
  r = cli("calibrate drill " + rec + " --pivot-s 0:0.9 --spin-s 0.5:0.9 --out " + (dir / "d.json").string());
  EXPECT_EQ(r.exit_code, 2);  // the cube, but this recording has no pv frames
  EXPECT_THAT(r.output, HasSubstr("no frames of the drill's sensor"));
  r = cli("calibrate drill " + rec + " --drill " + (sourceDir() / "resources/tools/ir_target_drill.json").string() +
          " --sensor stereo --pivot-s 0.5:0.9 --spin-s 0.5:0.9 --out " + (dir / "d.json").string());
  EXPECT_EQ(r.exit_code, 2);  // 0.4 s of pivoting: too little motion
  EXPECT_THAT(r.output, HasSubstr("the drill calibration is refused"));
}

}  // namespace
}  // namespace hipnav
