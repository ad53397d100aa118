// hipnav-cli register and reg-eval end to end: a simulated depth recording with a hand crossing the cone, the
// poses within the issue's bounds against the truth, no valid pose while the view is wrong, the cache reused, and
// bad input refused with the reason.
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

TEST(RegisterCli, TracksTheFemurThroughAnOcclusionAndEvaluates) {
  TempDir dir;
  const std::string rec = (dir / "rec").string(), poses = (dir / "poses.jsonl").string(), cache = (dir / "cache").string();
  const CliRun sim = cli("sim " + (sourceDir() / "resources/scenarios/register-occluded.json").string() + " --out " + rec);
  ASSERT_EQ(sim.exit_code, 0) << sim.output;
  const CliRun reg = cli("register " + rec + " --roi 0,0,700,70 --cache " + cache + " --out " + poses);
  ASSERT_EQ(reg.exit_code, 0) << reg.output;
  EXPECT_THAT(reg.output, HasSubstr("register: 300 depth frames"));
  EXPECT_THAT(reg.output, HasSubstr("the view is blocked"));  // the hand: no registration until it is gone

  std::ifstream in(poses);
  int lines = 0, blocked_reported = 0;
  for (std::string line; std::getline(in, line); ++lines) {
    const nlohmann::json j = nlohmann::json::parse(line);
    for (const char* key : {"t_s", "frame", "status", "cam_from_femur", "fitness", "rmse_mm", "occluded_fraction", "time_ms"})
      ASSERT_TRUE(j.contains(key)) << key << " in " << line;
    EXPECT_EQ(j["pose_valid"].get<bool>(), !j["cam_from_femur"].is_null());
    if (j.value("obstacle_points", 0) > 0) ++blocked_reported;
  }
  EXPECT_EQ(lines, 300);
  EXPECT_GT(blocked_reported, 10);

  const CliRun eval = cli("reg-eval " + rec + " --poses " + poses + " --json");
  ASSERT_EQ(eval.exit_code, 0) << eval.output;
  const nlohmann::json e = nlohmann::json::parse(eval.output);
  EXPECT_EQ(e["valid_but_wrong"], 0);
  EXPECT_LE(e["tre_entry_mm"]["mean"].get<double>(), 0.5);
  EXPECT_LE(e["rotation_error_deg"]["mean"].get<double>(), 0.5);
  EXPECT_GT(e["tracking_rate"].get<double>(), 0.7);  // all but the occlusion

  // A second run reads the model's descriptors from the cache.
  const CliRun again = cli("register " + rec + " --roi 0,0,700,70 --cache " + cache + " --out " + poses);
  EXPECT_THAT(again.output, HasSubstr("(from the cache)"));
}

TEST(RegisterCli, BadInputIsRefusedWithTheReason) {
  TempDir dir;
  const CliRun roi = cli("register " + dir.path().string() + " --roi 0,0,700 --out " + (dir / "p.jsonl").string());
  EXPECT_EQ(roi.exit_code, 2);
  EXPECT_THAT(roi.output, HasSubstr("expected X,Y,Z,R"));
  const CliRun behind = cli("register " + dir.path().string() + " --roi 0,0,-700,70 --out " + (dir / "p.jsonl").string());
  EXPECT_EQ(behind.exit_code, 2);
  EXPECT_THAT(behind.output, HasSubstr("in front of the camera"));
  const CliRun missing = cli("reg-eval " + dir.path().string() + " --poses " + (dir / "none.jsonl").string());
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_THAT(missing.output, HasSubstr("truth.jsonl"));
}

}  // namespace
}  // namespace hipnav
