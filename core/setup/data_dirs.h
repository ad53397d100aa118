// Where the programs find the data hipnav ships (the femur model, tool and marker definitions, rig files,
// scenarios, the demo plan): one rule for every executable, never the current directory.
//   1. HIPNAV_RESOURCE_DIR / HIPNAV_PLAN_DIR when set (an absolute or relative path, taken as given);
//   2. a program running from the build folder: the source checkout it was built from (developing);
//   3. otherwise, an installed program: <prefix>/share/hipnav/{resources,plans}, found from the program's own
//      location (<prefix>/bin), so an installation moved to another prefix still finds its data.
#pragma once

#include <filesystem>
#include <string>

namespace hipnav::setup {

std::filesystem::path resourceDir();  // throws hipnav::Error naming where it looked when the folder is missing
std::filesystem::path planDir();      // likewise, for the shipped plans (demo.plan.json)

// Whether a file is part of the shipped data (inside resourceDir() or planDir()): never written to.
bool isShippedData(const std::filesystem::path& file);
// Where a user's save of `file` goes by default: the file itself, or for a shipped plan a file of the same name in
// the user's plans folder (user_dirs::plans()).
std::filesystem::path userSaveLocation(const std::filesystem::path& file);

// Where the rule above looks, and why, for --help texts and error messages: "installed: /usr/share/hipnav".
std::string dataDirOrigin();

}  // namespace hipnav::setup
