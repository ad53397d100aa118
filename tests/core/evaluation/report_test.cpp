// The review's charts (pixels of a rendered box plot, both files written, bad figures refused) and the report
// (groups of two studies kept apart, --study, bands, a missing version left out, one HTML page with every figure).
#include <cairo.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <regex>
#include <set>

#include "base/error.h"
#include "base/file_io.h"
#include "evaluation/charts.h"
#include "evaluation/study_report.h"
#include "support/temp_dir.h"

namespace hipnav::evaluation {
namespace {

using hipnav::testing::TempDir;
using ::testing::HasSubstr;

struct Pixel {
  int r, g, b;
};
Pixel pixelAt(const std::filesystem::path& png, int x, int y, int* width = nullptr, int* height = nullptr) {
  cairo_surface_t* s = cairo_image_surface_create_from_png(png.c_str());
  EXPECT_EQ(cairo_surface_status(s), CAIRO_STATUS_SUCCESS) << png;
  cairo_surface_flush(s);
  if (width) *width = cairo_image_surface_get_width(s);
  if (height) *height = cairo_image_surface_get_height(s);
  const unsigned char* row = cairo_image_surface_get_data(s) + y * cairo_image_surface_get_stride(s);
  const auto argb = *reinterpret_cast<const std::uint32_t*>(row + 4 * x);
  cairo_surface_destroy(s);
  return {int(argb >> 16 & 255), int(argb >> 8 & 255), int(argb & 255)};
}

TEST(Charts, NiceTicksCoverTheRangeInRoundSteps) {
  EXPECT_THAT(niceTicks(0.84, 5.16, 6), ::testing::ElementsAre(0, 1, 2, 3, 4, 5, 6));
  EXPECT_THAT(niceTicks(-2.7, 2.7, 6), ::testing::ElementsAre(-3, -2, -1, 0, 1, 2, 3));
  EXPECT_THAT(niceTicks(0, 0.07, 4), ::testing::ElementsAre(0, 0.02, 0.04, 0.06, 0.08));
}

TEST(Charts, ABoxPlotIsDrawnWhereItsQuartilesAre) {
  TempDir dir;
  BoxPanel panel{"Position error", "mm", {"AR"}, {{1, 2, 3, 4, 5, std::numeric_limits<double>::quiet_NaN()}}, {3.0}};
  writeFigure({{panel}, {}}, dir / "box");
  int width = 0, height = 0;
  // One 480x420 panel: the plot spans x 64..464, y 36..360, the axis 0..6 (ticks of 1 around 1..5), so the box
  // (quartiles 2 and 4) fills x 224..304 between y 144 and 252.
  auto py = [](double v) { return static_cast<int>(36 + 324 * (6 - v) / 6); };
  const Pixel inside = pixelAt(dir / "box.png", 264, py(2.5), &width, &height);
  EXPECT_EQ(width, 480);
  EXPECT_EQ(height, 420);
  const Rgb c = groupColour(0);  // at 35 % over white
  EXPECT_NEAR(inside.r, 255 * (0.65 + 0.35 * c[0]), 3);
  EXPECT_NEAR(inside.g, 255 * (0.65 + 0.35 * c[1]), 3);
  EXPECT_NEAR(inside.b, 255 * (0.65 + 0.35 * c[2]), 3);
  const Pixel beside = pixelAt(dir / "box.png", 264 + 60, py(2.5));
  EXPECT_EQ(beside.r + beside.g + beside.b, 3 * 255);  // white: outside the box, off the grid lines
  const Pixel median = pixelAt(dir / "box.png", 264, py(3.0));
  EXPECT_LT(median.r + median.g + median.b, 3 * 80);  // the dark median line
  const std::string svg = readFileContent(dir / "box.svg");
  EXPECT_THAT(svg, HasSubstr("<svg"));
  EXPECT_THAT(svg, HasSubstr("<svg"));
  EXPECT_NE(svg.find("width=\"480"), std::string::npos);
}

TEST(Charts, RefusesFiguresItCannotDraw) {
  TempDir dir;
  EXPECT_THROW(writeFigure({}, dir / "empty"), InvalidInput);
  EXPECT_THROW(writeFigure({{BoxPanel{"t", "y", {"a", "b"}, {{1.0}}, {}}}, {}}, dir / "bad"), InvalidInput);
  ScatterPanel scatter{"t", "x", "y", {{"AR", {{1, 2}}}}, {{3, "3 mm", false}}};
  std::ofstream(dir / "a_file") << "x";
  EXPECT_THROW(writeFigure({{}, {scatter}}, dir / "a_file/s"), FileError);  // below a file: no folder can be made
  writeFigure({{}, {scatter}}, dir / "made/on/the/way/s");                  // a missing folder is made
  EXPECT_TRUE(std::filesystem::exists(dir / "made/on/the/way/s.png"));
  writeFigure({{}, {scatter}}, dir / "s");
  EXPECT_TRUE(std::filesystem::exists(dir / "s.png"));
  EXPECT_TRUE(std::filesystem::exists(dir / "s.svg"));
}

StoredTrial trial(const std::string& study, const std::string& group, const std::string& id, double position, double direction) {
  StoredTrial t;
  t.record.study = study;
  t.record.group = group;
  t.record.operator_name = group + "-op";
  t.record.points.id = t.errors.id = id;
  t.record.procedure_s = 300;
  t.errors.position_error_mm = position;
  t.errors.direction_error_deg = direction;
  t.errors.inclination_error_deg = direction / 2;
  t.errors.version_error_deg = study == "S2" ? std::numeric_limits<double>::quiet_NaN() : -direction / 2;
  t.errors.entry_offset_mm = {position / 2, -position / 3};
  t.errors.within_guidance = position < 3 && direction < 2.5;
  return t;
}

std::vector<StoredTrial> twoStudies() {
  return {trial("S1", "AR", "T1", 1.0, 1.0), trial("S1", "AR", "T2", 2.0, 1.5), trial("S1", "AR", "T3", 3.5, 2.0),
          trial("S1", "jig", "T4", 4.5, 4.0), trial("S1", "jig", "T5", 5.0, 5.0), trial("S1", "jig", "T6", 3.0, 3.5),
          trial("S2", "AR", "T1", 1.5, 0.5), trial("S2", "AR", "T2", 2.5, 1.0)};
}

TEST(StudyReport, KeepsGroupsOfTwoStudiesApart) {
  TempDir dir;
  ReportSettings settings;
  settings.bands = {parseBand("good:2:2")};
  const nlohmann::json r = writeStudyReport(twoStudies(), settings, dir / "all");
  EXPECT_EQ(r["trials"], 8);
  ASSERT_EQ(r["groups"].size(), 3u);
  EXPECT_EQ(r["groups"]["S1 / AR"]["n"], 3);
  EXPECT_EQ(r["groups"]["S2 / AR"]["n"], 2);
  EXPECT_DOUBLE_EQ(r["groups"]["S1 / AR"]["position_error_mm"]["mean"].get<double>(), 6.5 / 3);
  EXPECT_EQ(r["groups"]["S2 / AR"]["version_error_deg"]["n"], 0);  // no distal femur: left out, not zero
  EXPECT_EQ(r["groups"]["S1 / AR"]["bands"]["good"], 2);           // T1 and T2 (2.0 mm, 1.5 deg: limits included)
  EXPECT_EQ(r["groups"]["S1 / AR"]["bands"]["acceptable"], 3);
  EXPECT_EQ(r["groups"]["S1 / AR"]["bands"]["guidance"], 2);
  EXPECT_EQ(r["groups"]["S1 / jig"]["bands"]["acceptable"], 1);  // T6 (3.0 mm, 3.5 deg)
  EXPECT_TRUE(r["anova_groups"]["position_error_mm"].contains("p"));
  EXPECT_EQ(r["t_tests"].size(), 3u * 4u);
  ReportSettings twice;
  twice.bands = {parseBand("good:2:2"), parseBand("good:1:1")};
  EXPECT_THROW(writeStudyReport(twoStudies(), twice, dir / "twice"), InvalidInput);
  EXPECT_EQ(r["per_trial"].size(), 8u);
  EXPECT_TRUE(r["per_trial"][7]["version_error_deg"].is_null());
  EXPECT_TRUE(std::filesystem::exists(dir / "all/trials.csv"));
  // A group without versions is left out of the version ANOVA instead of making it unavailable.
  EXPECT_TRUE(r["anova_groups"]["version_error_deg"].contains("p"));
  EXPECT_EQ(r["anova_groups"]["version_error_deg"]["df_between"], 1);
  const std::string md = readFileContent(dir / "all/table1.md");
  EXPECT_THAT(md, HasSubstr("| S2 / AR | 2 | 2.00 +- 0.71 |"));
  EXPECT_THAT(md, HasSubstr("n/a"));
  EXPECT_THAT(readFileContent(dir / "all/table1.csv"), HasSubstr("position_error_mm_n,position_error_mm_mean"));

  settings.study = "S1";
  const nlohmann::json s1 = writeStudyReport(twoStudies(), settings, dir / "s1");
  EXPECT_EQ(s1["trials"], 6);
  EXPECT_EQ(s1["groups"]["AR"]["n"], 3);
  EXPECT_EQ(s1["groups"]["AR"]["version_error_deg"]["n"], 3);
  settings.study = "S3";
  EXPECT_THROW(writeStudyReport(twoStudies(), settings, dir / "s3"), InvalidInput);
}

TEST(StudyReport, OneHtmlPageHoldsEveryFigureWithIdsOfItsOwn) {
  TempDir dir;
  writeStudyReport(twoStudies(), {}, dir.path());
  const std::string html = readFileContent(dir / "report.html");
  EXPECT_THAT(html, HasSubstr("<h2>Table 1"));
  EXPECT_THAT(html, HasSubstr("One-way ANOVA across groups"));
  int svgs = 0;
  for (std::size_t at = html.find("<svg"); at != std::string::npos; at = html.find("<svg", at + 1)) ++svgs;
  EXPECT_EQ(svgs, 4);
  // Every id once in the page, and every reference resolves to one of them.
  std::set<std::string> ids;
  const std::regex id_re("id=\"([^\"]+)\""), ref_re("href=\"#([^\"]+)\"");
  for (auto it = std::sregex_iterator(html.begin(), html.end(), id_re); it != std::sregex_iterator(); ++it)
    EXPECT_TRUE(ids.insert((*it)[1]).second) << "id " << (*it)[1] << " twice";
  EXPECT_FALSE(ids.empty());
  for (auto it = std::sregex_iterator(html.begin(), html.end(), ref_re); it != std::sregex_iterator(); ++it)
    EXPECT_TRUE(ids.count((*it)[1])) << "dangling reference " << (*it)[1];
  for (const char* stem : {"boxplot_absolute", "boxplot_signed", "entry_scatter", "angle_scatter"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / (std::string(stem) + ".png"))) << stem;
    EXPECT_TRUE(std::filesystem::exists(dir / (std::string(stem) + ".svg"))) << stem;
  }
}

TEST(StudyReport, BandsAreParsedOrRefused) {
  const Band b = parseBand("good:2:1.5");
  EXPECT_EQ(b.name, "good");
  EXPECT_EQ(b.position_mm, 2.0);
  EXPECT_EQ(b.angle_deg, 1.5);
  for (const char* bad : {"good", "good:2", ":2:2", "good:x:2", "good:2:2deg", "good:-1:2", "good:2:0", "good:nan:2", "a,b:1:1",
                          "acceptable:1:1", "guidance:1:1"})
    EXPECT_THROW(parseBand(bad), InvalidInput) << bad;
}

}  // namespace
}  // namespace hipnav::evaluation
