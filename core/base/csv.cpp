#include "base/csv.h"

#include "base/error.h"

namespace hipnav {
namespace {

bool isSpace(char c) { return c == ' ' || c == '\t'; }

}  // namespace

std::vector<std::string> splitCsvLine(const std::string& line, const std::string& where) {
  std::vector<std::string> cells;
  std::string cell;
  std::size_t kept = 0;  // cell's length up to the last quoted or non-space character: what trimming keeps
  bool quoted = false;
  auto finish = [&] {
    cell.resize(kept);
    cells.push_back(cell);
    cell.clear();
    kept = 0;
  };
  for (std::size_t i = 0; i < line.size(); ++i) {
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
      kept = cell.size();
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      finish();
    } else if (isSpace(c) && cell.empty()) {
      // leading space of unquoted text
    } else {
      cell += c;
      if (!isSpace(c)) kept = cell.size();
    }
  }
  if (quoted) throw FormatError(where, "row", "a quoted cell is not closed");
  finish();
  return cells;
}

std::string csvCell(const std::string& s) {
  const bool plain = s.find_first_of(",\"\r\n") == std::string::npos && (s.empty() || (!isSpace(s.front()) && !isSpace(s.back()) && s.front() != '#'));
  if (plain) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + '"';
}

}  // namespace hipnav
