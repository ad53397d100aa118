#include "devices/openni2/sim_driver/recording_camera.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "base/error.h"

namespace hipnav::devices::openni2 {
namespace {

int sensorIndex(CameraSensor sensor) { return sensor == CameraSensor::depth ? 0 : 1; }

CameraMode modeOf(CameraSensor sensor, const sensors::PinholeIntrinsics& k, int width, int height, double rate_hz) {
  CameraMode mode{sensor, width, height, rate_hz, sensor == CameraSensor::depth ? 2 : 3};
  mode.horizontal_fov_rad = 2 * std::atan(width / (2 * k.fx));
  mode.vertical_fov_rad = 2 * std::atan(height / (2 * k.fy));
  // OpenNI2's depth codec (16z with tables) stores values below MAX_VALUE and indexes a 65535-entry table by value:
  // 65535 is the most it takes, and then a pixel of 65535 is refused (manualStep).
  mode.max_depth_mm = sensor == CameraSensor::depth ? 65535 : 0;
  return mode;
}

}  // namespace

bool isRecordingCameraUri(const std::string& uri) { return uri.rfind(kRecordingUriScheme, 0) == 0; }

RecordingCamera::RecordingCamera(const std::string& uri) : uri_(uri) {
  const std::string rest = uri.substr(std::strlen(kRecordingUriScheme));
  const std::size_t query = rest.find('?');
  folder_ = rest.substr(0, query);
  if (!folder_.is_absolute()) throw InvalidInput(uri + ": the recording must be an absolute path");
  if (query != std::string::npos) {
    const std::string keys = rest.substr(query + 1);
    for (std::size_t start = 0; start < keys.size();) {
      const std::size_t end = std::min(keys.find('&', start), keys.size());
      const std::string item = keys.substr(start, end - start);
      start = end + 1;
      const std::size_t equals = item.find('=');
      const std::string key = item.substr(0, equals);
      if (equals == std::string::npos || (key != "depth" && key != "color"))
        throw InvalidInput(uri + ": '" + item + "' is not depth=STREAM or color=STREAM");
      stream_name_[key == "depth" ? 0 : 1] = item.substr(equals + 1);
    }
  }
  session::RecordingReader probe = session::RecordingReader::open(folder_);
  std::optional<CameraMode> found[2];
  while (auto record = probe.next()) {
    for (int i = 0; i < 2; ++i) {
      if (record->stream != stream_name_[i] || found[i]) continue;
      double rate = 30;
      for (const auto& s : probe.streams())
        if (s.info.name == record->stream && s.info.nominal_rate_hz > 0) rate = s.info.nominal_rate_hz;
      if (const auto* d = std::get_if<sensors::DepthFrame>(record->frame.get()); d && i == 0)
        found[0] = modeOf(CameraSensor::depth, d->intrinsics, d->depth_mm.width, d->depth_mm.height, rate);
      else if (const auto* c = std::get_if<sensors::ColorFrame>(record->frame.get()); c && i == 1 && c->rgb.channels == 3)
        found[1] = modeOf(CameraSensor::color, c->intrinsics, c->rgb.width, c->rgb.height, rate);
      else
        throw InvalidInput(folder_.string() + ": stream '" + record->stream + "' is not a " + (i == 0 ? "depth" : "3-channel colour") + " stream");
    }
    if (found[0] && found[1]) break;
  }
  for (const auto& mode : found)
    if (mode) modes_.push_back(*mode);
  if (modes_.empty())
    throw InvalidInput(folder_.string() + ": no '" + stream_name_[0] + "' depth or '" + stream_name_[1] + "' colour frames");
  reader_.emplace(session::RecordingReader::open(folder_));
}

std::string RecordingCamera::failure() const {
  std::lock_guard lock(mutex_);
  return failure_;
}

VirtualCamera::Step RecordingCamera::manualStep(const std::vector<CameraSensor>& started, const FrameSink& sink) {
  std::lock_guard lock(mutex_);
  if (!failure_.empty()) return Step::ended;
  while (auto record = reader_->next()) {
    for (const CameraSensor sensor : started) {
      const int i = sensorIndex(sensor);
      if (record->stream != stream_name_[i]) continue;
      const CameraMode& m = *mode(sensor);
      const sensors::FrameHeader& header = sensors::headerOf(*record->frame);
      const std::int64_t time_us = (header.device_time_ns + 500) / 1000;
      const auto* d = std::get_if<sensors::DepthFrame>(record->frame.get());
      const auto* c = std::get_if<sensors::ColorFrame>(record->frame.get());
      const int width = d ? d->depth_mm.width : c ? c->rgb.width : 0, height = d ? d->depth_mm.height : c ? c->rgb.height : 0;
      if (width != m.width || height != m.height) failure_ = "frame " + std::to_string(header.sequence) + " of '" + record->stream + "' changes the image size";
      else if (time_us < 0) failure_ = "frame " + std::to_string(header.sequence) + " of '" + record->stream + "' is before the device clock's zero (OpenNI2's timestamps are unsigned)";
      else if (last_time_us_[i] && time_us <= *last_time_us_[i]) failure_ = "frame " + std::to_string(header.sequence) + " of '" + record->stream + "' is not after the one before";
      else if (header.sequence >= static_cast<std::uint64_t>(INT32_MAX)) failure_ = "frame " + std::to_string(header.sequence) + " of '" + record->stream + "' is past OpenNI2's frame index";
      if (d && failure_.empty() && std::find(d->depth_mm.data.begin(), d->depth_mm.data.end(), std::uint16_t(65535)) != d->depth_mm.data.end())
        failure_ = "frame " + std::to_string(header.sequence) + " of '" + record->stream + "' has a depth of 65535 mm, which OpenNI2's depth codec cannot store";
      if (!failure_.empty()) return Step::ended;
      last_time_us_[i] = time_us;
      const sensors::FramePtr frame = record->frame;
      sink(sensor, [frame, time_us, sequence = header.sequence](std::uint8_t* out) {
        if (const auto* depth = std::get_if<sensors::DepthFrame>(frame.get()))
          std::memcpy(out, depth->depth_mm.data.data(), depth->depth_mm.data.size() * sizeof(std::uint16_t));
        else
          std::memcpy(out, std::get<sensors::ColorFrame>(*frame).rgb.data.data(), std::get<sensors::ColorFrame>(*frame).rgb.data.size());
        return FrameStamp{static_cast<int>(sequence + 1), static_cast<std::uint64_t>(time_us)};
      });
      return Step::produced;
    }
  }
  return Step::ended;
}

}  // namespace hipnav::devices::openni2
