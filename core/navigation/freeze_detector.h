// A sensor that repeats itself is frozen: its clock does not advance, or its image is the last one again (a live
// sensor's noise changes most pixels from frame to frame). Shared by the headset's and the robot camera's trackers.
#pragma once

#include <algorithm>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "sensors/frames.h"

namespace hipnav::navigation {

constexpr std::size_t kFreezeSamples = 1024;  // pixels compared between frames

// Evenly spaced bytes of an image.
template <typename Image>
std::vector<std::uint8_t> sampleBytes(const Image& image) {
  const auto* bytes = reinterpret_cast<const std::uint8_t*>(image.data.data());
  const std::size_t size = image.data.size() * sizeof(image.data[0]);
  std::vector<std::uint8_t> out;
  if (size == 0) return out;
  const std::size_t step = std::max<std::size_t>(1, size / kFreezeSamples);
  for (std::size_t i = 0; i < size; i += step) out.push_back(bytes[i]);
  return out;
}

class FreezeDetector {
 public:
  // Whether this frame of `stream` repeats the last one's time or image sample.
  bool frozen(const std::string& stream, const sensors::FrameHeader& header, std::vector<std::uint8_t> sample) {
    auto [time, first] = last_device_time_.try_emplace(stream, header.device_time_ns);
    const bool repeated_time = !first && header.device_time_ns <= time->second;
    time->second = std::max(time->second, header.device_time_ns);
    auto& last = last_samples_[stream];
    const bool same_image = !sample.empty() && sample == last;
    last = std::move(sample);
    return repeated_time || same_image;
  }

 private:
  std::map<std::string, std::vector<std::uint8_t>> last_samples_;
  std::map<std::string, std::int64_t> last_device_time_;
};

}  // namespace hipnav::navigation
