// The measurements CSV: a good file, and one test per kind of bad row (the line and the column are named and
// nothing is returned).
#include "evaluation/measurements.h"

#include <gtest/gtest.h>

#include "base/error.h"

namespace hipnav::evaluation {
namespace {

const std::string kHeader = "# hipnav measurements v1\ntrial,study,group,operator,date,plan,procedure_s,point,x,y,z,units,notes\n";

std::string row(const std::string& trial, const std::string& point, const std::string& xyz, const std::string& units = "mm",
                const std::string& group = "AR") {
  return trial + ",S1," + group + ",op1,2026-12-01,plans/demo.plan.json,312," + point + "," + xyz + "," + units + ",\n";
}

TEST(Measurements, AGoodFileGivesItsTrials) {
  const std::string text = kHeader + row("T1", "F01", "1,2,3") + row("T1", "F02", "4,5,6") + row("T1", "F03", "7,8,10") +
                           row("T1", "entry", "10,10,10") + row("T1", "along", "12,10,10") + "\n" +
                           row("T2", "F01", "0.1,0.2,0.3", "cm", "conventional") + row("T2", "entry", "1,1,1", "cm", "conventional") +
                           row("T2", "along", "2,1,1", "cm", "conventional");
  const auto trials = parseMeasurementsCsv(text, "m.csv");
  ASSERT_EQ(trials.size(), 2u);
  EXPECT_EQ(trials[0].points.id, "T1");
  EXPECT_EQ(trials[0].group, "AR");
  EXPECT_EQ(trials[0].procedure_s, 312);
  EXPECT_EQ(trials[0].points.fiducials_mm.size(), 3u);
  EXPECT_EQ(trials[0].points.fiducials_mm[2].second, Eigen::Vector3d(7, 8, 10));
  EXPECT_EQ(trials[0].points.along_mm, Eigen::Vector3d(12, 10, 10));
  EXPECT_EQ(trials[1].group, "conventional");
  EXPECT_EQ(trials[1].points.fiducials_mm[0].second, Eigen::Vector3d(1, 2, 3));  // cm to mm
  EXPECT_EQ(trials[1].first_line, 9);
}

TEST(Measurements, BadRowsNameTheLineAndTheColumn) {
  const std::string t1 = row("T1", "F01", "1,2,3") + row("T1", "entry", "10,10,10") + row("T1", "along", "12,10,10");
  struct Case {
    std::string text;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {"trial,point,x,y,z\nT1,F01,1,2,3\n", "m.csv:1: study"},
      {kHeader + row("T1", "F01", "1,two,3"), "m.csv:3: y: not a finite number: 'two'"},
      {kHeader + row("T1", "F01", "1,nan,3"), "m.csv:3: y"},
      {kHeader + row("T1", "F01", "1,2,3", "inch"), "m.csv:3: units: 'inch' is not mm, cm or m"},
      {kHeader + row("T1", "F01", "1,2,3") + row("T1", "F02", "1,2,3", "cm"), "m.csv:4: units: trial T1 mixes units"},
      {kHeader + row("T1", "F01", "1,2,3") + row("T1", "F02", "1,2,3", "mm", "other"), "m.csv:4: group"},
      {kHeader + row("T1", "F01", "1,2,3") + row("T1", "F01", "1,2,4"), "m.csv:4: point: F01 is given twice"},
      {kHeader + row("T1", "F01", "1,2,3") + row("T1", "along", "1,2,4"), "m.csv:3: point: trial T1 has no 'entry' point"},
      {kHeader + t1 + row("T2", "F01", "1,2,3") + row("T1", "F02", "1,2,3"), "m.csv:7: trial: trial T1 of study S1 appears again"},
      {kHeader + "T1,S1,AR,op1\n", "m.csv:3: row: 4 cells"},
      {"# nothing\n", "m.csv: header"},
      {"trial,trial,study\n", "m.csv:1: trial: the header names this column twice"},
      {kHeader + "T1,S1,AR,op1,2026-12-01,p,312,F01,1,2,3,mm,\"open\n", "m.csv:3: row: a quoted cell is not closed"},
      {kHeader + row("T1", "F01", "1,2,3") + "T1,S1,AR,op1,2026-12-01,plans/demo.plan.json,99,F02,1,2,3,mm,\n",
       "m.csv:4: procedure_s"},
  };
  for (const Case& c : cases) {
    try {
      parseMeasurementsCsv(c.text, "m.csv");
      ADD_FAILURE() << c.expected;
    } catch (const FormatError& e) {
      EXPECT_NE(std::string(e.what()).find(c.expected), std::string::npos) << e.what() << "\nexpected: " << c.expected;
    }
  }
  EXPECT_THROW(readMeasurementsCsv("/nonexistent/m.csv"), FileError);
  // A byte order mark before the header is skipped.
  const std::string bom = "\xEF\xBB\xBF" + kHeader.substr(kHeader.find('\n') + 1) + row("T1", "F01", "1,2,3") +
                          row("T1", "entry", "1,2,4") + row("T1", "along", "1,2,5");
  EXPECT_EQ(parseMeasurementsCsv(bom, "m.csv").size(), 1u);
}

TEST(Measurements, KeysTrialsByStudyAndTakesAPlusSign) {
  // Two studies may both have a T1; a spreadsheet's "+1.5" is a number.
  const std::string text = kHeader + row("T1", "F01", "+1,2,3") + row("T1", "entry", "1,2,4") + row("T1", "along", "1,2,5") +
                           "T1,S2,AR,op1,2026-12-01,p.json,,entry,1,2,3,mm,\nT1,S2,AR,op1,2026-12-01,p.json,,along,1,2,4,mm,\n";
  const auto trials = parseMeasurementsCsv(text, "m.csv");
  ASSERT_EQ(trials.size(), 2u);
  EXPECT_EQ(trials[0].points.fiducials_mm[0].second.x(), 1.0);
  EXPECT_EQ(trials[1].study, "S2");
  EXPECT_THROW(parseMeasurementsCsv(kHeader + row("T1", "F01", "+-1,2,3"), "m.csv"), FormatError);
  // A mistyped study in the middle of a trial's rows is named as such, not only as a missing point.
  const std::string typo = kHeader + row("T1", "F01", "1,2,3") + row("T1", "entry", "1,2,4") +
                           "T1,S9,AR,op1,2026-12-01,plans/demo.plan.json,312,along,1,2,5,mm,\n";
  try {
    parseMeasurementsCsv(typo, "m.csv");
    ADD_FAILURE();
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("is 'study' mistyped?"), std::string::npos) << e.what();
  }
}

TEST(Measurements, CsvAndJsonWritersRoundTrip) {
  std::vector<TrialRecord> trials(2);
  for (int i = 0; i < 2; ++i) {
    TrialRecord& t = trials[i];
    t.points.id = "T" + std::to_string(i);
    t.study = "S, with comma";
    t.group = i ? "jig" : "AR";
    t.operator_name = "op \"one\"";
    t.date = "2026-12-01";
    t.plan = "plans/demo.plan.json";
    t.procedure_s = i ? 0 : 301.25;
    t.notes = i ? "" : "drill slipped";
    t.points.fiducials_mm = {{"F01", {0.1, 1.0 / 3.0, -7}}, {"F02", {1e-9, 2, 3}}, {"F03", {4, 5, 6.5}}};
    t.points.entry_mm = {10, 11, 12};
    t.points.along_mm = {10, 11, 37};
  }
  auto expectSame = [&](const std::vector<TrialRecord>& back) {
    ASSERT_EQ(back.size(), trials.size());
    for (size_t i = 0; i < trials.size(); ++i) {
      EXPECT_EQ(back[i].points.id, trials[i].points.id);
      EXPECT_EQ(back[i].study, trials[i].study);
      EXPECT_EQ(back[i].operator_name, trials[i].operator_name);
      EXPECT_EQ(back[i].procedure_s, trials[i].procedure_s);
      EXPECT_EQ(back[i].notes, trials[i].notes);
      ASSERT_EQ(back[i].points.fiducials_mm.size(), 3u);
      EXPECT_EQ(back[i].points.fiducials_mm[0].second, trials[i].points.fiducials_mm[0].second);  // 17 digits: exact
      EXPECT_EQ(back[i].points.along_mm, trials[i].points.along_mm);
    }
  };
  expectSame(parseMeasurementsCsv(formatMeasurementsCsv(trials), "w.csv"));
  expectSame(parseMeasurementsJson(measurementsJson(trials).dump(), "w.json"));
  // Cells the reader would otherwise take for a comment or trim.
  trials[1].points.id = "#2";
  trials[1].group = " jig ";
  expectSame(parseMeasurementsCsv(formatMeasurementsCsv(trials), "w.csv"));
  EXPECT_EQ(parseMeasurementsCsv(formatMeasurementsCsv(trials), "w.csv")[1].group, " jig ");
  trials[0].notes = "two\nlines";
  EXPECT_THROW(formatMeasurementsCsv(trials), InvalidInput);
}

TEST(Measurements, JsonFileWithDirectionAndItsFaults) {
  const std::string head = R"({"format": "hipnav-measurements", "version": 1, "trials": [)";
  const std::string trial = R"({"trial": "T1", "study": "S1", "group": "AR", "operator": "op1", "plan": "p.json", "units": "cm",
      "points": [{"name": "F01", "xyz": [1, 2, 3]}, {"name": "entry", "xyz": [1, 1, 1]}], "direction": [0, 0, -2]})";
  const auto trials = parseMeasurementsJson(head + trial + "]}", "m.json");
  ASSERT_EQ(trials.size(), 1u);
  EXPECT_EQ(trials[0].points.fiducials_mm[0].second, Eigen::Vector3d(10, 20, 30));
  EXPECT_EQ(trials[0].points.entry_mm, Eigen::Vector3d(10, 10, 10));
  EXPECT_EQ(trials[0].points.along_mm, Eigen::Vector3d(10, 10, 10 - kAlongFromDirectionMm));
  EXPECT_EQ(trials[0].location, "m.json: trials[0]");

  auto with = [&](const std::string& from, const std::string& to) {
    std::string t = trial;
    t.replace(t.find(from), from.size(), to);
    return head + t + "]}";
  };
  struct Case {
    std::string text, expected;
  };
  const std::vector<Case> cases = {
      {R"({"format": "other", "version": 1, "trials": []})", "m.json: format"},
      {R"({"format": "hipnav-measurements", "version": 2, "trials": []})", "m.json: version: this build reads version 1"},
      {with("\"cm\"", "\"inch\""), "trials[0].units: 'inch' is not mm, cm or m"},
      {with("[1, 2, 3]", "[1, \"2\", 3]"), "trials[0].points[0].xyz"},
      {with("\"F01\"", "\"entry\""), "trials[0].points[1].name: entry is given twice"},
      {with(", \"direction\": [0, 0, -2]", ""), "trials[0].points: trial T1 has no 'along' point and no direction"},
      {with("[0, 0, -2]", "[0, 0, 0]"), "trials[0].direction: zero vector"},
      {with("\"direction\"", "\"directon\""), "trials[0].directon: unknown field"},
      {with("\"group\": \"AR\",", "\"group\": \"AR\", \"group\": \"jig\","), "group: this key is given twice"},
      {with("\"xyz\": [1, 2, 3]}", "\"xyz\": [1, 2, 3], \"units\": \"m\"}"), "trials[0].points[0].units: unknown field"},
      {head + trial + ", " + trial + "]}", "trials[1].trial: trial T1 of study S1 is given twice"},
      {"[1, 2]", "m.json"},
  };
  for (const Case& c : cases) {
    try {
      parseMeasurementsJson(c.text, "m.json");
      ADD_FAILURE() << c.expected;
    } catch (const FormatError& e) {
      EXPECT_NE(std::string(e.what()).find(c.expected), std::string::npos) << e.what() << "\nexpected: " << c.expected;
    }
  }
}

}  // namespace
}  // namespace hipnav::evaluation
