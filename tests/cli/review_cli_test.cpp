// hipnav-cli review import and report on a generated study with known errors: 3 groups x 6 trials on the demo
// plan, the phantom digitized in a shifted and turned frame, each hole off the plan by a known distance and angle.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "evaluation/study_database.h"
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

// The simulated study of the issue: 3 groups x 30 trials digitized in frames of their own, no digitizer noise.
// Every trial's errors are the known ones to 1e-6, and the report's statistics are scipy.stats' on the known
// errors (tests/data/review/scipy_reference.py recomputes the values below).
struct ScipyReference {
  const char* measure;
  double mean[3], sd[3];
  double anova_f, anova_p, welch_t, welch_p, student_t, student_p;  // ANOVA of the 3 groups; t-tests author vs volunteers
};
const ScipyReference kScipy[] = {
    {"position_error_mm", {1.7279006688959295, 1.5711954592293438, 2.080527807345974}, {0.7195242479340108, 0.6183764305164886, 0.8031222705824271}, 3.9640078661622082, 0.022512874988976913, -1.7911777705823406, 0.07854546494723155, -1.7911777705823406, 0.07848286886839573},
    {"direction_error_deg", {1.4517305922978372, 1.6958007626623233, 1.9680086628404765}, {0.7420059782914807, 0.857070120588169, 0.9882099793315743}, 2.654266172124847, 0.07604439149206685, -2.2882635374213374, 0.026076208876895525, -2.2882635374213374, 0.0257846313389507},
    {"inclination_error_deg", {0.09819954255099346, -0.017094737870716113, 0.28459683314624495}, {1.177428342577124, 1.138181671227011, 1.4852325443031826}, 0.42674740619037344, 0.6539870429908976, -0.5386625116319657, 0.5922882457131139, -0.5386625116319657, 0.5921812589111941},
    {"version_error_deg", {-0.033896359193528555, -0.40089026753488427, 1.0517096403334103}, {1.4187199177167331, 1.8055032917906237, 1.638859817697008}, 6.452128627534196, 0.0024388421409196437, -2.743136029943706, 0.008126318262063913, -2.743136029943706, 0.00808270259535563},
};

void expectRelative(double actual, double expected, const std::string& what) {
  EXPECT_NEAR(actual, expected, 1e-7 * std::max(1.0, std::abs(expected))) << what;
}

class SimulatedStudy : public ::testing::TestWithParam<const char*> {};

TEST_P(SimulatedStudy, ReproducesTheKnownErrorsAndScipysStatistics) {
  TempDir dir;
  const std::string measurements = (dir / (std::string("study.") + GetParam())).string();
  const CliRun sim = cli("review simulate --plan " + (sourceDir() / "plans/demo.plan.json").string() + " --out " +
                         measurements + " --truth " + (dir / "truth.json").string());
  ASSERT_EQ(sim.exit_code, 0) << sim.output;
  const std::string db = (dir / "study.sqlite").string();
  const CliRun import = cli("review import --db " + db + " " + measurements);
  ASSERT_EQ(import.exit_code, 0) << import.output;
  EXPECT_THAT(import.output, HasSubstr("imported 90 trials"));

  const nlohmann::json truth = nlohmann::json::parse(std::ifstream(dir / "truth.json"));
  const auto trials = evaluation::StudyDatabase(db).trials();
  ASSERT_EQ(trials.size(), 90u);
  ASSERT_EQ(truth["trials"].size(), 90u);
  double worst_mm = 0, worst_deg = 0;
  for (size_t i = 0; i < trials.size(); ++i) {
    const auto& known = truth["trials"][i];
    const auto& e = trials[i].errors;
    ASSERT_EQ(trials[i].record.points.id, known["trial"].get<std::string>());
    worst_mm = std::max({worst_mm, std::abs(e.position_error_mm - known["position_error_mm"].get<double>()),
                         std::abs(e.entry_offset_mm.x() - known["entry_u_mm"].get<double>()),
                         std::abs(e.entry_offset_mm.y() - known["entry_v_mm"].get<double>())});
    worst_deg = std::max({worst_deg, std::abs(e.direction_error_deg - known["direction_error_deg"].get<double>()),
                          std::abs(e.inclination_error_deg - known["inclination_error_deg"].get<double>()),
                          std::abs(e.version_error_deg - known["version_error_deg"].get<double>())});
    EXPECT_LT(e.fre_mm, 1e-6);
  }
  EXPECT_LT(worst_mm, 1e-6);
  EXPECT_LT(worst_deg, 1e-6);

  const CliRun report = cli("review report --db " + db + " --out " + (dir / "report").string() + " --json --band good:2:2");
  ASSERT_EQ(report.exit_code, 0) << report.output;
  const nlohmann::json r = nlohmann::json::parse(report.output);
  const char* groups[] = {"author", "author+obstacle", "volunteers"};
  for (const auto& ref : kScipy) {
    for (int g = 0; g < 3; ++g) {
      const auto& d = r["groups"][groups[g]][ref.measure];
      EXPECT_EQ(d["n"], 30);
      expectRelative(d["mean"].get<double>(), ref.mean[g], std::string(ref.measure) + " mean " + groups[g]);
      expectRelative(d["sd"].get<double>(), ref.sd[g], std::string(ref.measure) + " sd " + groups[g]);
    }
    const auto& a = r["anova_groups"][ref.measure];
    expectRelative(a["f"].get<double>(), ref.anova_f, std::string(ref.measure) + " F");
    expectRelative(a["p"].get<double>(), ref.anova_p, std::string(ref.measure) + " p");
    bool found = false;
    for (const auto& t : r["t_tests"])
      if (t["measure"] == ref.measure && t["groups"][0] == "author" && t["groups"][1] == "volunteers") {
        found = true;
        expectRelative(t["welch"]["t"].get<double>(), ref.welch_t, std::string(ref.measure) + " Welch t");
        expectRelative(t["welch"]["p"].get<double>(), ref.welch_p, std::string(ref.measure) + " Welch p");
        expectRelative(t["student"]["t"].get<double>(), ref.student_t, std::string(ref.measure) + " Student t");
        expectRelative(t["student"]["p"].get<double>(), ref.student_p, std::string(ref.measure) + " Student p");
      }
    EXPECT_TRUE(found) << ref.measure;
  }
  // The bands, counted from the known errors.
  int good = 0;
  for (int i = 0; i < 30; ++i)
    good += truth["trials"][i]["position_error_mm"].get<double>() <= 2 && truth["trials"][i]["direction_error_deg"].get<double>() <= 2;
  EXPECT_EQ(r["groups"]["author"]["bands"]["good"], good);
  for (const char* f : {"report.html", "table1.csv", "table1.md", "statistics.json", "boxplot_absolute.png", "boxplot_signed.svg",
                        "entry_scatter.png", "entry_scatter.svg", "angle_scatter.png", "angle_scatter.svg"})
    EXPECT_TRUE(std::filesystem::exists(dir / "report" / f)) << f;
}

INSTANTIATE_TEST_SUITE_P(Formats, SimulatedStudy, ::testing::Values("csv", "json"));

}  // namespace
}  // namespace hipnav
