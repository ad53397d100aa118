// The measurements CSV reader.
#include "evaluation/measurements.h"

#include <charconv>
#include <cmath>
#include <map>
#include <set>
#include <sstream>

#include "base/error.h"
#include "base/file_io.h"

namespace hipnav::evaluation {
namespace {

const char* const kColumns[] = {"trial", "study", "group", "operator", "date", "plan", "procedure_s",
                                "point", "x", "y", "z", "units", "notes"};
constexpr size_t kColumnCount = sizeof(kColumns) / sizeof(kColumns[0]);

// The cells of one line (RFC 4180 quoting; a quote left open is an error: quoted line breaks are not supported).
std::vector<std::string> splitCsv(const std::string& line, const std::string& where) {
  std::vector<std::string> cells;
  std::string cell;
  bool quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        cell += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        cell += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      cells.push_back(cell);
      cell.clear();
    } else {
      cell += c;
    }
  }
  if (quoted) throw FormatError(where, "row", "a quoted cell is not closed");
  cells.push_back(cell);
  for (auto& s : cells) {  // trim spaces
    s.erase(0, s.find_first_not_of(" \t"));
    s.erase(s.find_last_not_of(" \t") + 1);
  }
  return cells;
}

double number(const std::string& cell, const std::string& where, const char* column) {
  double v = 0;
  const char* end = cell.data() + cell.size();
  const auto result = std::from_chars(cell.data(), end, v);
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
  std::set<std::string> finished;  // trial ids whose rows have ended
  std::map<std::string, double> units_of;  // per trial: mm per unit
  std::map<std::string, std::set<std::string>> points_of;  // per trial: the point names given
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos || line.rfind('#', 0) == 0) continue;
    const std::string where = source + ":" + std::to_string(line_no);
    if (line_no == 1 && line.rfind("\xEF\xBB\xBF", 0) == 0) line.erase(0, 3);  // a UTF-8 byte order mark
    std::vector<std::string> cells = splitCsv(line, where);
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
    if (trials.empty() || trials.back().points.id != id) {
      if (finished.count(id))
        throw FormatError(where, "trial", "trial " + id + " appears again after other trials (a duplicated trial id?)");
      if (!trials.empty()) finished.insert(trials.back().points.id);
      TrialRecord t;
      t.points.id = id;
      t.study = cell("study");
      t.group = cell("group");
      t.operator_name = cell("operator");
      t.date = cell("date");
      t.plan = cell("plan");
      t.procedure_s = cell("procedure_s").empty() ? 0 : number(cell("procedure_s"), where, "procedure_s");
      t.first_line = line_no;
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
    const double scale = unit == "mm" ? 1.0 : unit == "cm" ? 10.0 : unit == "m" ? 1000.0 : 0.0;
    if (scale == 0) throw FormatError(where, "units", "'" + unit + "' is not mm, cm or m");
    const auto [it, first] = units_of.try_emplace(id, scale);
    if (!first && it->second != scale) throw FormatError(where, "units", "trial " + id + " mixes units");
    const Eigen::Vector3d p = scale * Eigen::Vector3d(number(cell("x"), where, "x"), number(cell("y"), where, "y"),
                                                      number(cell("z"), where, "z"));
    const std::string& point = cell("point");
    if (point.empty()) throw FormatError(where, "point", "empty");
    if (!points_of[id].insert(point).second)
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
      if (!points_of[t.points.id].count(needed))
        throw FormatError(source + ":" + std::to_string(t.first_line), "point",
                          "trial " + t.points.id + " has no '" + needed + "' point");
  return trials;
}

std::vector<TrialRecord> readMeasurementsCsv(const std::filesystem::path& file) {
  return parseMeasurementsCsv(readFileContent(file), file.string());
}

}  // namespace hipnav::evaluation
