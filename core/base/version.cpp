#include "base/version.h"

namespace hipnav {

const char* version() { return HIPNAV_VERSION; }

}  // namespace hipnav
