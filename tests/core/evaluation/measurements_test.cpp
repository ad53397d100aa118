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

}  // namespace
}  // namespace hipnav::evaluation
