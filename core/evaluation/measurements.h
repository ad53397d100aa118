// Post-operative measurements: the points a digitizer took on each drilled phantom, as a CSV file or a JSON file
// (version 1 of both; docs/review-format.md).
//
//   # hipnav measurements v1
//   trial,study,group,operator,date,plan,procedure_s,point,x,y,z,units,notes
//   T001,AR-2026,AR,op1,2026-12-01,plans/demo.plan.json,312,F01,12.31,-4.02,101.77,mm,
//   T001,AR-2026,AR,op1,2026-12-01,plans/demo.plan.json,312,entry,20.02,31.11,99.86,mm,
//   T001,AR-2026,AR,op1,2026-12-01,plans/demo.plan.json,312,along,17.60,19.76,90.12,mm,
//
// One row per digitized point, in the digitizer's frame: the plan's fiducials by name, `entry` (the hole's entry)
// and `along` (a second point on its axis, deeper). The trial's other columns repeat on its rows and must agree,
// except `notes` (those of its rows are joined). `units` is mm, cm or m (one per trial); `procedure_s` and `notes`
// may be empty. A UTF-8 byte order mark is skipped; quoted cells may not span lines. Lines starting with '#' and empty
// lines are skipped. Any bad row fails the whole file, naming the line and the column: nothing is imported half-way.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "evaluation/trial_errors.h"

namespace hipnav::evaluation {

struct TrialRecord {
  std::string study, group, operator_name, date, plan, notes;
  double procedure_s = 0;  // 0 when not given
  DigitizedTrial points;   // in mm
  int first_line = 0;      // where the trial starts in a CSV file (0 for JSON)
  std::string location;    // for messages: "file:line" or "file: trials[i]"
};

// Throws FileError when the file cannot be read, FormatError naming "file:line" and the column otherwise (a
// missing header column, a non-numeric or non-finite cell, an unknown unit, a trial whose metadata or units change
// between rows, a point given twice, a trial without entry or along, a trial id used again after other trials).
std::vector<TrialRecord> readMeasurementsCsv(const std::filesystem::path& file);
std::vector<TrialRecord> parseMeasurementsCsv(const std::string& text, const std::string& source);

// The JSON form: {"format": "hipnav-measurements", "version": 1, "trials": [{"trial", "study", "group", "operator",
// "date", "plan", "procedure_s", "units", "notes", "points": [{"name": "F01", "xyz": [x, y, z]}, ...]}]} with the
// points `entry` and `along`, or `entry` and a "direction" (the drilling sense; `along` is then put 20 mm deeper).
// Throws FormatError naming the field (e.g. "trials[3].points[2].xyz[1]") for the same faults as the CSV, an unknown
// field or a key given twice.
constexpr double kAlongFromDirectionMm = 20.0;
std::vector<TrialRecord> parseMeasurementsJson(const std::string& text, const std::string& source);
// By the extension: .json is JSON, anything else CSV.
std::vector<TrialRecord> readMeasurements(const std::filesystem::path& file);

// Writers of both forms (points in mm, full precision). The CSV writer throws InvalidInput for a line break in a cell.
std::string formatMeasurementsCsv(const std::vector<TrialRecord>& trials);
nlohmann::json measurementsJson(const std::vector<TrialRecord>& trials);

}  // namespace hipnav::evaluation
