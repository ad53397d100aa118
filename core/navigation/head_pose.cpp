// Pose history: interpolation of a moving frame's pose at a measurement's instant.
#include "navigation/head_pose.h"

#include <algorithm>
#include <cstdlib>

namespace hipnav::navigation {

constexpr std::int64_t kNearestNs = 5'000'000;

bool PoseHistory::add(std::int64_t t_ns, const geometry::Rigid3& fixed_from_moving) {
  if (!samples_.empty() && t_ns <= samples_.back().t_ns) return false;
  samples_.push_back({t_ns, fixed_from_moving});
  while (samples_.size() > 2 && samples_.front().t_ns < t_ns - span_ns_) samples_.pop_front();
  return true;
}

std::optional<geometry::Rigid3> PoseHistory::at(std::int64_t t_ns) const {
  if (samples_.empty()) return std::nullopt;
  const auto after = std::lower_bound(samples_.begin(), samples_.end(), t_ns,
                                      [](const Sample& s, std::int64_t t) { return s.t_ns < t; });
  if (after != samples_.end() && after->t_ns == t_ns) return after->fixed_from_moving;
  if (after != samples_.end() && after != samples_.begin()) {
    const Sample& a = *(after - 1);
    const Sample& b = *after;
    if (b.t_ns - a.t_ns > max_gap_ns_) return std::nullopt;
    return geometry::interpolate(a.fixed_from_moving, b.fixed_from_moving,
                                 static_cast<double>(t_ns - a.t_ns) / static_cast<double>(b.t_ns - a.t_ns));
  }
  // Before the first or after the last sample: only a near one will do (no extrapolation of motion).
  const Sample& nearest = after == samples_.end() ? samples_.back() : samples_.front();
  if (std::llabs(nearest.t_ns - t_ns) <= kNearestNs) return nearest.fixed_from_moving;
  return std::nullopt;
}

}  // namespace hipnav::navigation
