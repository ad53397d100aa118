// hipnav-cli review import and report on a generated study with known errors: 3 groups x 6 trials on the demo
// plan, the phantom digitized in a shifted and turned frame, each hole off the plan by a known distance and angle.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <Eigen/Geometry>
#include <array>
#include <cstdio>
#include <iomanip>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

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

Eigen::Vector3d vec(const nlohmann::json& j) { return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()}; }

// The study: group g, trial k has position error 1 + 0.5 g + 0.1 k mm and direction error 1 + 0.3 g + 0.2 k deg.
std::string study(double* mean_position, double* mean_direction) {
  std::ifstream in(sourceDir() / "plans/demo.plan.json");
  const nlohmann::json plan = nlohmann::json::parse(in);
  const Eigen::Vector3d entry = vec(plan["guide_hole"]["entry_mm"]), d = vec(plan["guide_hole"]["direction"]).normalized();
  const Eigen::Vector3d u = d.unitOrthogonal(), v = d.cross(u);
  const Eigen::Isometry3d digitizer_from_model = Eigen::Translation3d(250, -40, 10) * Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.2, 1, 0.3).normalized());
  std::ostringstream csv;
  csv << "# hipnav measurements v1\ntrial,study,group,operator,date,plan,procedure_s,point,x,y,z,units,notes\n";
  const char* groups[] = {"AR", "conventional", "jig"};
  for (int g = 0; g < 3; ++g) {
    mean_position[g] = mean_direction[g] = 0;
    for (int k = 0; k < 6; ++k) {
      const double position = 1 + 0.5 * g + 0.1 * k, angle = (1 + 0.3 * g + 0.2 * k) * 3.14159265358979323846 / 180;
      mean_position[g] += position / 6;
      mean_direction[g] += (1 + 0.3 * g + 0.2 * k) / 6;
      const Eigen::Vector3d hole_entry = entry + position * (std::cos(k) * u + std::sin(k) * v);
      const Eigen::Vector3d hole_dir = Eigen::AngleAxisd(angle, std::cos(2 * k) * u + std::sin(2 * k) * v) * d;
      auto row = [&](const std::string& point, const Eigen::Vector3d& model) {
        const Eigen::Vector3d p = digitizer_from_model * model;
        csv << "T" << g << k << ",S1," << groups[g] << ",op" << k % 2 << ",2026-12-01," << (sourceDir() / "plans/demo.plan.json").string()
            << ",300," << point << std::setprecision(17) << "," << p.x() << "," << p.y() << "," << p.z() << ",mm,\n";
      };
      for (const auto& f : plan["fiducials"]) row(f["name"], vec(f["position_mm"]));
      row("entry", hole_entry);
      row("along", hole_entry + 25 * hole_dir);
    }
  }
  return csv.str();
}

TEST(ReviewCli, ImportAndReportReproduceTheKnownErrors) {
  TempDir dir;
  double position[3], direction[3];
  writeFile(dir / "study.csv", study(position, direction));
  const std::string db = (dir / "study.sqlite").string();
  const CliRun import = cli("review import --db " + db + " " + (dir / "study.csv").string());
  ASSERT_EQ(import.exit_code, 0) << import.output;
  EXPECT_THAT(import.output, HasSubstr("imported 18 trials"));
  const CliRun report = cli("review report --db " + db + " --out " + (dir / "report").string() + " --json");
  ASSERT_EQ(report.exit_code, 0) << report.output;
  const nlohmann::json r = nlohmann::json::parse(report.output);
  const char* groups[] = {"AR", "conventional", "jig"};
  for (int g = 0; g < 3; ++g) {
    const auto& j = r["groups"][groups[g]];
    EXPECT_EQ(j["position_error_mm"]["n"], 6);
    EXPECT_NEAR(j["position_error_mm"]["mean"].get<double>(), position[g], 1e-6) << groups[g];
    EXPECT_NEAR(j["direction_error_deg"]["mean"].get<double>(), direction[g], 1e-6) << groups[g];
  }
  EXPECT_TRUE(r["anova_groups"]["position_error_mm"].contains("p"));
  EXPECT_LT(r["anova_groups"]["position_error_mm"]["p"].get<double>(), 0.001);  // the groups differ by design
  EXPECT_EQ(r["t_tests"].size(), 3u * 4u);
  EXPECT_TRUE(std::filesystem::exists(dir / "report/table1.csv"));
  EXPECT_TRUE(std::filesystem::exists(dir / "report/table1.md"));
  // The same file again: every trial is already there, nothing is imported twice.
  const CliRun again = cli("review import --db " + db + " " + (dir / "study.csv").string());
  EXPECT_EQ(again.exit_code, 2);
  EXPECT_THAT(again.output, HasSubstr("is already in study S1"));
  const CliRun text = cli("review report --db " + db + " --out " + (dir / "r2").string());
  EXPECT_THAT(text.output, HasSubstr("18 trials"));
  EXPECT_THAT(text.output, HasSubstr("| AR | 6 | 1.25 +- 0.19 |"));  // 1.0-1.5 mm: mean 1.25, SD 0.187
  EXPECT_THAT(text.output, HasSubstr("ANOVA across groups, position_error_mm: F(2, 15)"));
  EXPECT_THAT(text.output, HasSubstr("written:"));
}

TEST(ReviewCli, BadMeasurementsImportNothing) {
  TempDir dir;
  double position[3], direction[3];
  std::string text = study(position, direction);
  // Trial T11 loses all but two fiducials: the file is refused and the database stays empty.
  std::istringstream lines(text);
  std::ostringstream kept;
  int t11_fiducials = 0;
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind("T11,", 0) == 0 && line.find(",F") != std::string::npos && ++t11_fiducials > 2) continue;
    kept << line << '\n';
  }
  writeFile(dir / "bad.csv", kept.str());
  const std::string db = (dir / "study.sqlite").string();
  const CliRun r = cli("review import --db " + db + " " + (dir / "bad.csv").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("trial 'T11': 2 fiducials, at least 3 are needed; nothing was imported"));
  EXPECT_THAT(cli("review report --db " + db + " --out " + (dir / "r").string()).output, HasSubstr("no trials"));
  writeFile(dir / "units.csv", "trial,study,group,operator,date,plan,procedure_s,point,x,y,z,units,notes\nT1,S,G,o,d,p.json,,F01,1,2,3,feet,\n");
  const CliRun units = cli("review import --db " + db + " " + (dir / "units.csv").string());
  EXPECT_EQ(units.exit_code, 2);
  EXPECT_THAT(units.output, HasSubstr("units.csv:2: units: 'feet' is not mm, cm or m"));
}

}  // namespace
}  // namespace hipnav
