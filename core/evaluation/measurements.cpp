// The measurements CSV reader.
#include "evaluation/measurements.h"

#include <charconv>
#include <cmath>
#include <iomanip>
#include <map>
#include <set>
#include <sstream>

#include "base/csv.h"
#include "base/error.h"
#include "base/file_io.h"
#include "base/json_reader.h"

namespace hipnav::evaluation {
namespace {

const char* const kColumns[] = {"trial", "study", "group", "operator", "date", "plan", "procedure_s",
                                "point", "x", "y", "z", "units", "notes"};
constexpr size_t kColumnCount = sizeof(kColumns) / sizeof(kColumns[0]);

// 0 for a unit the files do not allow.
double mmPerUnit(const std::string& unit) { return unit == "mm" ? 1.0 : unit == "cm" ? 10.0 : unit == "m" ? 1000.0 : 0.0; }

double number(const std::string& cell, const std::string& where, const char* column) {
  double v = 0;
  const char* begin = cell.data();
  const char* end = begin + cell.size();
  if (cell.size() > 1 && cell[0] == '+' && cell[1] != '-') ++begin;  // spreadsheets write "+1.5"; from_chars does not take it
  const auto result = std::from_chars(begin, end, v);
  if (cell.empty() || result.ec != std::errc() || result.ptr != end || !std::isfinite(v))
    throw FormatError(where, column, "not a finite number: '" + cell + "'");
  return v;
}

}  // namespace

std::vector<TrialRecord> parseMeasurementsCsv(const std::string& text, const std::string& source) {
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  std::vector<std::string> header;
  std::map<std::string, size_t> column;
  std::vector<TrialRecord> trials;
  // A trial is its study and id: two studies may both have a T001.
  using TrialKey = std::pair<std::string, std::string>;
  std::set<TrialKey> finished;  // trials whose rows have ended
  std::map<TrialKey, double> units_of;  // per trial: mm per unit
  std::map<TrialKey, std::set<std::string>> points_of;  // per trial: the point names given
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos || line.rfind('#', 0) == 0) continue;
    const std::string where = source + ":" + std::to_string(line_no);
    if (line_no == 1 && line.rfind("\xEF\xBB\xBF", 0) == 0) line.erase(0, 3);  // a UTF-8 byte order mark
    std::vector<std::string> cells = splitCsvLine(line, where);
    if (header.empty()) {
      header = cells;
      for (size_t i = 0; i < header.size(); ++i)
        if (!column.emplace(header[i], i).second) throw FormatError(where, header[i], "the header names this column twice");
      for (const char* name : kColumns)
        if (!column.count(name)) throw FormatError(where, name, "the header has no such column");
      continue;
    }
    if (cells.size() != header.size())
      throw FormatError(where, "row", std::to_string(cells.size()) + " cells, the header has " + std::to_string(header.size()));
    auto cell = [&](const char* name) -> const std::string& { return cells[column.at(name)]; };
    const std::string& id = cell("trial");
    if (id.empty()) throw FormatError(where, "trial", "empty");
    const TrialKey key{cell("study"), id};
    if (trials.empty() || TrialKey{trials.back().study, trials.back().points.id} != key) {
      if (finished.count(key))
        throw FormatError(where, "trial", "trial " + id + " of study " + key.first +
                                              " appears again after other trials (a duplicated trial id?)");
      if (!trials.empty()) finished.insert({trials.back().study, trials.back().points.id});
      TrialRecord t;
      t.points.id = id;
      t.study = cell("study");
      t.group = cell("group");
      t.operator_name = cell("operator");
      t.date = cell("date");
      t.plan = cell("plan");
      t.procedure_s = cell("procedure_s").empty() ? 0 : number(cell("procedure_s"), where, "procedure_s");
      t.first_line = line_no;
      t.location = where;
      trials.push_back(t);
    }
    TrialRecord& t = trials.back();
    if (!cell("notes").empty()) t.notes += (t.notes.empty() ? "" : "; ") + cell("notes");  // notes of every row
    if ((cell("procedure_s").empty() ? 0 : number(cell("procedure_s"), where, "procedure_s")) != t.procedure_s)
      throw FormatError(where, "procedure_s", "'" + cell("procedure_s") + "' differs from the trial's first row");
    for (const auto& [name, value] : {std::pair<const char*, const std::string*>{"study", &t.study}, {"group", &t.group},
                                      {"operator", &t.operator_name}, {"date", &t.date}, {"plan", &t.plan}})
      if (cell(name) != *value)
        throw FormatError(where, name, "'" + cell(name) + "' differs from the trial's first row ('" + *value + "')");
    const std::string& unit = cell("units");
    const double scale = mmPerUnit(unit);
    if (scale == 0) throw FormatError(where, "units", "'" + unit + "' is not mm, cm or m");
    const auto [it, first] = units_of.try_emplace(key, scale);
    if (!first && it->second != scale) throw FormatError(where, "units", "trial " + id + " mixes units");
    const Eigen::Vector3d p = scale * Eigen::Vector3d(number(cell("x"), where, "x"), number(cell("y"), where, "y"),
                                                      number(cell("z"), where, "z"));
    const std::string& point = cell("point");
    if (point.empty()) throw FormatError(where, "point", "empty");
    if (!points_of[key].insert(point).second)
      throw FormatError(where, "point", point + " is given twice in trial " + id);
    if (point == "entry")
      t.points.entry_mm = p;
    else if (point == "along")
      t.points.along_mm = p;
    else
      t.points.fiducials_mm.emplace_back(point, p);
  }
  if (header.empty()) throw FormatError(source, "header", "no header line");
  for (const TrialRecord& t : trials)
    for (const char* needed : {"entry", "along"})
      if (!points_of[{t.study, t.points.id}].count(needed)) {
        // The same id in another study right after it is more likely a mistyped 'study' cell than two trials.
        std::string hint;
        for (const TrialRecord& other : trials)
          if (other.points.id == t.points.id && other.study != t.study)
            hint = " (rows of trial " + t.points.id + " at line " + std::to_string(other.first_line) + " name study '" +
                   other.study + "': is 'study' mistyped?)";
        throw FormatError(source + ":" + std::to_string(t.first_line), "point",
                          "trial " + t.points.id + " has no '" + needed + "' point" + hint);
      }
  return trials;
}

std::vector<TrialRecord> readMeasurementsCsv(const std::filesystem::path& file) {
  return parseMeasurementsCsv(readFileContent(file), file.string());
}

std::vector<TrialRecord> parseMeasurementsJson(const std::string& text, const std::string& source) {
  const nlohmann::json doc = parseJsonText(text, source);
  const JsonObjectReader root(doc, source);
  if (root.string("format") != "hipnav-measurements") root.fail("format", "expected \"hipnav-measurements\"");
  if (root.integer("version") != 1) root.fail("version", "this build reads version 1");
  const nlohmann::json& list = root.array("trials");
  std::vector<TrialRecord> trials;
  std::set<std::pair<std::string, std::string>> seen;
  for (size_t i = 0; i < list.size(); ++i) {
    const JsonObjectReader t(list[i], source, "trials[" + std::to_string(i) + "]");
    TrialRecord r;
    r.points.id = t.string("trial");
    if (r.points.id.empty()) t.fail("trial", "empty");
    r.study = t.string("study");
    r.group = t.string("group");
    r.operator_name = t.string("operator");
    r.date = t.string("date", "");
    r.plan = t.string("plan");
    r.procedure_s = t.number("procedure_s", 0.0);
    r.notes = t.string("notes", "");
    r.location = source + ": trials[" + std::to_string(i) + "]";
    if (!seen.insert({r.study, r.points.id}).second)
      t.fail("trial", "trial " + r.points.id + " of study " + r.study + " is given twice");
    const std::string unit = t.string("units");
    const double scale = mmPerUnit(unit);
    if (scale == 0) t.fail("units", "'" + unit + "' is not mm, cm or m");
    const nlohmann::json& points = t.array("points");
    std::set<std::string> names;
    for (size_t k = 0; k < points.size(); ++k) {
      const JsonObjectReader p(points[k], source, t.fieldPath("points") + "[" + std::to_string(k) + "]");
      const std::string name = p.string("name");
      if (name.empty()) p.fail("name", "empty");
      if (!names.insert(name).second) p.fail("name", name + " is given twice in trial " + r.points.id);
      const Eigen::Vector3d xyz = scale * p.vector3("xyz");
      for (const auto& key : p.unreadKeys()) p.fail(key, "unknown field (a typo?)");
      if (name == "entry")
        r.points.entry_mm = xyz;
      else if (name == "along")
        r.points.along_mm = xyz;
      else
        r.points.fiducials_mm.emplace_back(name, xyz);
    }
    if (!names.count("entry")) t.fail("points", "trial " + r.points.id + " has no 'entry' point");
    const bool has_direction = t.has("direction");  // entry + drilling direction instead of a second point
    const Eigen::Vector3d direction = has_direction ? t.vector3("direction") : Eigen::Vector3d::Zero();
    for (const auto& key : t.unreadKeys()) t.fail(key, "unknown field (a typo?)");  // first: a typo explains the rest
    if (has_direction) {
      if (names.count("along")) t.fail("direction", "give either an 'along' point or a direction, not both");
      if (direction.norm() < 1e-9) t.fail("direction", "zero vector");
      r.points.along_mm = r.points.entry_mm + kAlongFromDirectionMm * direction.normalized();
    } else if (!names.count("along")) {
      t.fail("points", "trial " + r.points.id + " has no 'along' point and no direction");
    }
    trials.push_back(std::move(r));
  }
  for (const auto& key : root.unreadKeys()) root.fail(key, "unknown field (a typo?)");
  return trials;
}

std::vector<TrialRecord> readMeasurements(const std::filesystem::path& file) {
  const std::string text = readFileContent(file);
  return file.extension() == ".json" ? parseMeasurementsJson(text, file.string()) : parseMeasurementsCsv(text, file.string());
}


std::string formatMeasurementsCsv(const std::vector<TrialRecord>& trials) {
  std::ostringstream out;
  out << "# hipnav measurements v1\n";
  for (size_t i = 0; i < kColumnCount; ++i) out << (i ? "," : "") << kColumns[i];
  out << '\n' << std::setprecision(17);
  for (const TrialRecord& t : trials) {
    for (const char c : t.notes + t.study + t.group + t.operator_name + t.date + t.plan + t.points.id)
      if (c == '\n' || c == '\r') throw InvalidInput("trial " + t.points.id + ": a line break cannot be written to the CSV");
    bool first = true;
    auto row = [&](const std::string& name, const Eigen::Vector3d& p) {
      out << csvCell(t.points.id) << ',' << csvCell(t.study) << ',' << csvCell(t.group) << ',' << csvCell(t.operator_name)
          << ',' << csvCell(t.date) << ',' << csvCell(t.plan) << ',';
      if (t.procedure_s != 0) out << t.procedure_s;
      out << ',' << csvCell(name) << ',' << p.x() << ',' << p.y() << ',' << p.z() << ",mm," << (first ? csvCell(t.notes) : "") << '\n';
      first = false;
    };
    for (const auto& [name, p] : t.points.fiducials_mm) row(name, p);
    row("entry", t.points.entry_mm);
    row("along", t.points.along_mm);
  }
  return out.str();
}

nlohmann::json measurementsJson(const std::vector<TrialRecord>& trials) {
  nlohmann::json list = nlohmann::json::array();
  for (const TrialRecord& t : trials) {
    nlohmann::json points = nlohmann::json::array();
    auto add = [&](const std::string& name, const Eigen::Vector3d& p) { points.push_back({{"name", name}, {"xyz", {p.x(), p.y(), p.z()}}}); };
    for (const auto& [name, p] : t.points.fiducials_mm) add(name, p);
    add("entry", t.points.entry_mm);
    add("along", t.points.along_mm);
    list.push_back({{"trial", t.points.id}, {"study", t.study}, {"group", t.group}, {"operator", t.operator_name},
                    {"date", t.date}, {"plan", t.plan}, {"procedure_s", t.procedure_s}, {"units", "mm"},
                    {"notes", t.notes}, {"points", points}});
  }
  return {{"format", "hipnav-measurements"}, {"version", 1}, {"trials", list}};
}

}  // namespace hipnav::evaluation
