// Head pose history: interpolation of the headset's pose at a measurement's instant.
#include "navigation/head_pose.h"

#include <algorithm>
#include <cstdlib>

namespace hipnav::navigation {

constexpr std::int64_t kNearestNs = 5'000'000;

bool HeadPoseHistory::add(std::int64_t t_ns, const geometry::Rigid3& anchor_from_holo) {
  if (!samples_.empty() && t_ns <= samples_.back().t_ns) return false;
  samples_.push_back({t_ns, anchor_from_holo});
  while (samples_.size() > 2 && samples_.front().t_ns < t_ns - span_ns_) samples_.pop_front();
  return true;
}

std::optional<geometry::Rigid3> HeadPoseHistory::at(std::int64_t t_ns) const {
  if (samples_.empty()) return std::nullopt;
  const auto after = std::lower_bound(samples_.begin(), samples_.end(), t_ns,
                                      [](const Sample& s, std::int64_t t) { return s.t_ns < t; });
  if (after != samples_.end() && after->t_ns == t_ns) return after->anchor_from_holo;
  if (after != samples_.end() && after != samples_.begin()) {
    const Sample& a = *(after - 1);
    const Sample& b = *after;
    if (b.t_ns - a.t_ns > max_gap_ns_) return std::nullopt;
    return geometry::interpolate(a.anchor_from_holo, b.anchor_from_holo,
                                 static_cast<double>(t_ns - a.t_ns) / static_cast<double>(b.t_ns - a.t_ns));
  }
  // Before the first or after the last sample: only a near one will do (no extrapolation of head motion).
  const Sample& nearest = after == samples_.end() ? samples_.back() : samples_.front();
  if (std::llabs(nearest.t_ns - t_ns) <= kNearestNs) return nearest.anchor_from_holo;
  return std::nullopt;
}

}  // namespace hipnav::navigation
