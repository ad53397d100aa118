// hipnav's version (the project's, from CMake), as every program's --version and the package give it.
#pragma once

namespace hipnav {

const char* version();  // "MAJOR.MINOR.PATCH"

}  // namespace hipnav
