// Where the shipped resources and plans are found (setup/data_dirs.h: HIPNAV_RESOURCE_DIR, HIPNAV_PLAN_DIR,
// the checkout when run from the build folder, <prefix>/share/hipnav when installed).
#include "commands.h"
#include "setup/live_setup.h"

namespace hipnav::cli {

std::filesystem::path resourceDir() { return setup::resourceDir(); }
std::filesystem::path planDir() { return setup::planDir(); }

}  // namespace hipnav::cli
