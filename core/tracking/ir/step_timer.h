// Per-step timing of the IR trackers (private to core/tracking/ir).
#pragma once

#include <chrono>

namespace hipnav::tracking::ir {

using Clock = std::chrono::steady_clock;
inline double msSince(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

}  // namespace hipnav::tracking::ir
