// The depth camera through OpenNI2 from the command line, on the simulator's camera (the driver plugin in the
// build's private folder): register on the live camera gives the poses register gives on `sim`'s recording of the
// same scenario; a capture exported to .oni and imported again keeps every frame; an unplugged camera is reported
// and comes back; bad input is refused with the reason.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "support/cli_run.h"
#include "support/temp_dir.h"

namespace hipnav {
namespace {

using hipnav::testing::cli;
using hipnav::testing::CliRun;
using hipnav::testing::sourceDir;
using hipnav::testing::TempDir;
using ::testing::HasSubstr;

std::vector<nlohmann::json> jsonLines(const std::filesystem::path& file) {
  std::vector<nlohmann::json> lines;
  std::ifstream in(file);
  for (std::string line; std::getline(in, line);) lines.push_back(nlohmann::json::parse(line));
  return lines;
}

std::string camera(const std::string& scenario, const std::string& query = "pace=manual") {
  return "\"openni2:hipnav-sim://" + (sourceDir() / "resources/scenarios" / scenario).string() + "?" + query + "\"";
}

// The target: the same poses on the live camera as on the recording, given the camera's calibration.
TEST(Openni2Cli, RegisterOnTheSimulatorsCameraGivesTheRecordingsPoses) {
  TempDir dir;
  std::ofstream(dir / "xtion.json") << R"({"format": "hipnav-depth-camera-calibration", "version": 1,
    "depth": {"width": 640, "height": 480, "fx": 570.3, "fy": 570.3, "cx": 319.5, "cy": 239.5}})";
  const CliRun sim = cli("sim " + (sourceDir() / "resources/scenarios/register-depth.json").string() + " --duration 2 --out " + (dir / "rec").string());
  ASSERT_EQ(sim.exit_code, 0) << sim.output;
  const std::string common = " --roi 0,0,700,70 --cache " + (dir / "cache").string();
  const CliRun recorded = cli("register " + (dir / "rec").string() + common + " --out " + (dir / "a.jsonl").string());
  ASSERT_EQ(recorded.exit_code, 0) << recorded.output;
  const CliRun live = cli("register --source " + camera("register-depth.json") + " --duration 2 --camera-calibration " +
                          (dir / "xtion.json").string() + common + " --out " + (dir / "b.jsonl").string());
  ASSERT_EQ(live.exit_code, 0) << live.output;
  EXPECT_THAT(live.output, HasSubstr("openni2 depth: "));
  EXPECT_THAT(live.output, HasSubstr(" 0 dropped by the device"));
  const auto a = jsonLines(dir / "a.jsonl"), b = jsonLines(dir / "b.jsonl");
  ASSERT_EQ(a.size(), 60u);
  ASSERT_EQ(b.size(), a.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(b[i]["frame"], a[i]["frame"]);
    EXPECT_NEAR(b[i]["t_s"].get<double>(), a[i]["t_s"].get<double>(), 1e-6);
    EXPECT_EQ(b[i]["cam_from_femur"], a[i]["cam_from_femur"]) << "frame " << i;
    EXPECT_EQ(b[i]["status"], a[i]["status"]);
  }
}

TEST(Openni2Cli, ACaptureGoesToOniAndBackWithEveryFrame) {
  TempDir dir;
  nlohmann::json scenario = nlohmann::json::parse(std::ifstream(sourceDir() / "resources/scenarios/register-depth.json"));
  scenario["color_camera"] = {{"enabled", true}, {"rate_hz", 30}, {"samples_per_pixel", 1}};
  std::ofstream(dir / "camera.json") << scenario.dump();
  const std::string uri = "\"openni2:hipnav-sim://" + (dir / "camera.json").string() + "?pace=manual&resources=" + (sourceDir() / "resources").string() + "\"";
  const CliRun capture = cli("rec capture --source " + uri + " --duration 1 --out " + (dir / "cap").string());
  ASSERT_EQ(capture.exit_code, 0) << capture.output;
  EXPECT_THAT(capture.output, HasSubstr("openni2 depth"));
  EXPECT_THAT(capture.output, HasSubstr("openni2 color"));
  const CliRun exported = cli("rec export " + (dir / "cap").string() + " --oni " + (dir / "cap.oni").string());
  ASSERT_EQ(exported.exit_code, 0) << exported.output;
  EXPECT_THAT(exported.output, HasSubstr("its zero padding cut"));
  const CliRun imported = cli("rec import " + (dir / "cap.oni").string() + " --out " + (dir / "back").string());
  ASSERT_EQ(imported.exit_code, 0) << imported.output;
  const CliRun a = cli("rec info --json " + (dir / "cap").string()), b = cli("rec info --json " + (dir / "back").string());
  const auto ja = nlohmann::json::parse(a.output), jb = nlohmann::json::parse(b.output);
  std::map<std::string, int> frames_a, frames_b;
  for (const auto& s : ja["streams"]) frames_a[s["name"]] = s["frames"];
  for (const auto& s : jb["streams"]) frames_b[s["name"]] = s["frames"];
  EXPECT_GT(frames_a["depth"], 0);
  EXPECT_EQ(frames_b, frames_a);
  // An .oni is no recording folder, and an existing file is not replaced.
  EXPECT_THAT(cli("rec export " + (dir / "cap").string() + " --oni " + (dir / "cap.oni").string()).output, HasSubstr("exists"));
  EXPECT_THAT(cli("rec export " + (dir / "cap").string() + " --oni x.oni --stream depth").output, HasSubstr("no --stream or --out with it"));
}

TEST(Openni2Cli, AnUnpluggedCameraIsReportedAndReopened) {
  TempDir dir;
  const CliRun capture = cli("rec capture --source " + camera("register-depth.json", "pace=manual&unplug_at=0.5&replug_after=0.3") +
                             " --duration 3 --out " + (dir / "cap").string());
  ASSERT_EQ(capture.exit_code, 0) << capture.output;
  EXPECT_THAT(capture.output, HasSubstr("2 openings"));
}

TEST(Openni2Cli, BadInputIsRefusedWithTheReason) {
  TempDir dir;
  EXPECT_THAT(cli("register --source openni2:no-such-camera --roi 0,0,700,70 --out " + (dir / "p.jsonl").string()).output,
              HasSubstr("cannot open no-such-camera"));
  EXPECT_THAT(cli("register --source \"openni2:hipnav-sim://relative.json\" --roi 0,0,700,70 --out " + (dir / "p.jsonl").string()).output,
              HasSubstr("absolute path"));
  EXPECT_THAT(cli("register --roi 0,0,700,70 --out " + (dir / "p.jsonl").string()).output, HasSubstr("give a recording DIR or --source"));
  std::ofstream(dir / "bad.oni") << "not an oni file";
  const CliRun bad = cli("rec import " + (dir / "bad.oni").string() + " --out " + (dir / "x").string());
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_THAT(bad.output, HasSubstr("OpenNI2 cannot play it"));
  const CliRun devices = cli("devices");
  EXPECT_EQ(devices.exit_code, 0) << devices.output;
  EXPECT_THAT(devices.output, HasSubstr("libHipnavSim.so.0"));
}

}  // namespace
}  // namespace hipnav
