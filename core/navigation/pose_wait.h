// Frames taken in a moving frame wait for the pose after them (the head pose for the headset's sensors, the flange
// pose for the robot-held camera), so each is carried with the pose of its own instant: at most one per stream; a
// newer frame replaces a waiting one, which is then tracked with the poses there are.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "sensors/frames.h"

namespace hipnav::navigation {

class PoseWait {
 public:
  using Ready = std::vector<std::pair<std::string, sensors::FramePtr>>;  // (stream, frame) to track now, in order

  // A pose arrived at `pose_time_ns`: the frames waiting at or before it.
  Ready release(std::int64_t pose_time_ns) {
    Ready ready;
    for (auto it = waiting_.begin(); it != waiting_.end();) {
      if (sensors::headerOf(*it->second).device_time_ns <= pose_time_ns) {
        ready.emplace_back(it->first, it->second);
        it = waiting_.erase(it);
      } else {
        ++it;
      }
    }
    return ready;
  }
  // A frame of `stream`: ready now when the poses reach its time; else it waits, and the frame it replaces is ready.
  Ready admit(const std::string& stream, const sensors::FramePtr& frame, std::optional<std::int64_t> latest_pose_ns) {
    Ready ready;
    if (latest_pose_ns && sensors::headerOf(*frame).device_time_ns <= *latest_pose_ns) {
      ready.emplace_back(stream, frame);
      return ready;
    }
    if (const auto it = waiting_.find(stream); it != waiting_.end()) {
      ready.emplace_back(stream, it->second);  // its pose never came
      waiting_.erase(it);
    }
    waiting_[stream] = frame;
    return ready;
  }

 private:
  std::map<std::string, sensors::FramePtr> waiting_;
};

}  // namespace hipnav::navigation
