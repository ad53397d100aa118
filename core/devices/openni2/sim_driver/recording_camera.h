// A hipnav recording's depth and colour frames as a camera the driver plugin serves (virtual_camera.h), so OpenNI2's
// own Recorder can write them into an .oni file (`rec export --oni`). Named by a URI,
//   hipnav-rec:///absolute/path/recording[?depth=STREAM&color=STREAM]
// (streams "depth" and "color" unless named; a recording without one has no such sensor). Manual pace only: each
// frame once, in recorded order, each stream's frames with their device times in microseconds (which must be >= 0
// and increasing, as OpenNI2's timestamps are) and their sequence + 1 as the frame index.
#pragma once

#include <mutex>
#include <optional>
#include <string>

#include "devices/openni2/sim_driver/virtual_camera.h"
#include "session/recording.h"

namespace hipnav::devices::openni2 {

constexpr const char* kRecordingUriScheme = "hipnav-rec://";
bool isRecordingCameraUri(const std::string& uri);

class RecordingCamera final : public VirtualCamera {
 public:
  // Opens the recording and reads each stream's first frame for its mode; throws FileError / FormatError /
  // InvalidInput (a stream of another kind, frames of different sizes, no depth or colour stream at all).
  explicit RecordingCamera(const std::string& uri);
  const std::string& uri() const override { return uri_; }
  const std::vector<CameraMode>& modes() const override { return modes_; }
  bool manual() const override { return true; }
  Step manualStep(const std::vector<CameraSensor>& started, const FrameSink& sink) override;
  // Why the camera ended before the recording's last frame (a frame the format of .oni cannot hold), or empty.
  std::string failure() const override;

 private:
  std::string uri_;
  std::filesystem::path folder_;
  std::string stream_name_[2] = {"depth", "color"};
  std::vector<CameraMode> modes_;
  mutable std::mutex mutex_;
  std::optional<session::RecordingReader> reader_;
  std::optional<std::int64_t> last_time_us_[2];
  std::string failure_;
};

}  // namespace hipnav::devices::openni2
