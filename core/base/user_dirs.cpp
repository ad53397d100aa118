#include "base/user_dirs.h"

#include <cstdlib>

namespace hipnav::user_dirs {
namespace {

// The specification: a variable that is unset, empty or not an absolute path is ignored. Without HOME either (a
// service account), the system's temporary folder holds the user's files rather than the current directory.
std::filesystem::path base(const char* variable, const char* below_home) {
  if (const char* value = std::getenv(variable); value && *value && std::filesystem::path(value).is_absolute())
    return value;
  if (const char* home = std::getenv("HOME"); home && *home) return std::filesystem::path(home) / below_home;
  return std::filesystem::temp_directory_path() / below_home;
}

}  // namespace

std::filesystem::path data() { return base("XDG_DATA_HOME", ".local/share") / "hipnav"; }
std::filesystem::path cache() { return base("XDG_CACHE_HOME", ".cache") / "hipnav"; }
std::filesystem::path plans() { return data() / "plans"; }
std::filesystem::path recordings() { return data() / "recordings"; }
std::filesystem::path studies() { return data() / "studies"; }

}  // namespace hipnav::user_dirs
