// CSV cells (RFC 4180 quoting) as hipnav's CSV files read and write them: one line per record (quoted line breaks
// are not supported), spaces around unquoted text trimmed, text inside quotes kept as it is.
#pragma once

#include <string>
#include <vector>

namespace hipnav {

// The cells of one line. Throws FormatError naming `where` for a quote left open.
std::vector<std::string> splitCsvLine(const std::string& line, const std::string& where);
// A cell as written: quoted when it holds a separator, a quote, a line break, spaces at either end, or starts
// with '#' (which would make the line a comment).
std::string csvCell(const std::string& text);

}  // namespace hipnav
