// A moving frame's recent poses (the headset against its spatial anchor, the robot's flange against its base), so
// that each measurement taken in the moving frame is carried into the fixed one with the pose of its own instant.
#pragma once

#include <cstdint>
#include <deque>
#include <optional>

#include "geometry/rigid3.h"

namespace hipnav::navigation {

class PoseHistory {
 public:
  // Keeps poses over the last `span_ns`; interpolates between two no further apart than `max_gap_ns`.
  explicit PoseHistory(std::int64_t span_ns = 1'000'000'000, std::int64_t max_gap_ns = 50'000'000)
      : span_ns_(span_ns), max_gap_ns_(max_gap_ns) {}

  // Poses arrive in time order; an older or repeated stamp is ignored (returns false).
  bool add(std::int64_t device_time_ns, const geometry::Rigid3& fixed_from_moving);
  // fixed_from_moving at `device_time_ns`: interpolated between the samples around it, or the nearest sample
  // within 5 ms; nothing when the samples around it are too far apart or it is outside the kept span.
  std::optional<geometry::Rigid3> at(std::int64_t device_time_ns) const;
  void clear() { samples_.clear(); }
  // The newest sample's time (nothing when empty).
  std::optional<std::int64_t> latest() const {
    return samples_.empty() ? std::nullopt : std::optional<std::int64_t>(samples_.back().t_ns);
  }

 private:
  struct Sample {
    std::int64_t t_ns;
    geometry::Rigid3 fixed_from_moving;
  };
  std::int64_t span_ns_, max_gap_ns_;
  std::deque<Sample> samples_;
};
using HeadPoseHistory = PoseHistory;  // anchor_from_holo

}  // namespace hipnav::navigation
