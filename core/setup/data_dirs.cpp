#include "setup/data_dirs.h"

#include <cstdlib>
#include <system_error>

#include "base/error.h"
#include "base/user_dirs.h"

namespace hipnav::setup {
namespace {

// The running program's own file (Linux: the kernel's link, valid whatever the current directory or argv[0]).
std::filesystem::path programFile() {
  std::error_code error;
  const std::filesystem::path file = std::filesystem::read_symlink("/proc/self/exe", error);
  return error ? std::filesystem::path() : file;
}

bool isInside(const std::filesystem::path& file, const std::filesystem::path& folder) {
  const std::filesystem::path relative = file.lexically_normal().lexically_relative(folder.lexically_normal());
  return !relative.empty() && *relative.begin() != "..";
}

struct DataRoot {
  std::filesystem::path folder;  // holds resources/ and plans/
  std::string origin;
};

// The build folder's programs read the checkout; everything else the installed layout next to the program.
DataRoot dataRoot() {
  const std::filesystem::path program = programFile();
  if (!program.empty() && isInside(program, HIPNAV_BINARY_DIR)) return {HIPNAV_SOURCE_DIR, "the source checkout"};
  const std::filesystem::path bin = program.empty() ? std::filesystem::path("/usr/bin") : program.parent_path();
  return {(bin / HIPNAV_DATA_FROM_BIN).lexically_normal(), "installed"};
}

std::filesystem::path dataFolder(const char* variable, const char* name) {
  if (const char* value = std::getenv(variable); value && *value) {
    if (!std::filesystem::is_directory(value))
      throw Error(std::string(variable) + "=" + value + ": not a folder (it names where hipnav's " + name + " are)");
    return value;
  }
  const DataRoot root = dataRoot();
  const std::filesystem::path folder = root.folder / name;
  if (!std::filesystem::is_directory(folder))
    throw Error("hipnav's " + std::string(name) + " are not in " + folder.string() + " (" + root.origin +
                "); reinstall hipnav or set " + variable + " to the folder that holds them");
  return folder;
}

}  // namespace

std::filesystem::path resourceDir() { return dataFolder("HIPNAV_RESOURCE_DIR", "resources"); }
std::filesystem::path planDir() { return dataFolder("HIPNAV_PLAN_DIR", "plans"); }

bool isShippedData(const std::filesystem::path& file) {
  std::error_code error;
  const std::filesystem::path absolute = std::filesystem::weakly_canonical(file, error);
  if (error) return false;
  for (const auto& folder : {resourceDir(), planDir()})
    if (isInside(absolute, std::filesystem::weakly_canonical(folder, error))) return true;
  return false;
}

std::filesystem::path userSaveLocation(const std::filesystem::path& file) {
  return isShippedData(file) ? user_dirs::plans() / file.filename() : file;
}

std::string dataDirOrigin() {
  const DataRoot root = dataRoot();
  return root.origin + ": " + root.folder.string();
}

}  // namespace hipnav::setup
