// Whole-file reads and crash-safe whole-file writes.
#pragma once

#include <filesystem>
#include <string>

namespace hipnav {

// Throws FileError when the file cannot be opened or read.
std::string readFileContent(const std::filesystem::path& file);
// Writes through a temporary file renamed into place, so a crash never leaves a half-written file. A missing
// folder on the way is made. Throws FileError.
void writeFileAtomically(const std::filesystem::path& file, const std::string& content);

}  // namespace hipnav
