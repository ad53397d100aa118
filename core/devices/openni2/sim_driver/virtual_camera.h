// What the driver plugin serves as an OpenNI2 device, free of OpenNI2's types: the simulator's camera
// (hipnav-sim://, sim_camera.h) or a hipnav recording's depth and colour frames (hipnav-rec://,
// recording_camera.h: how `rec export --oni` hands them to OpenNI2's own Recorder).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace hipnav::devices::openni2 {

enum class CameraSensor { depth, color };

// One sensor's stream as the device offers it: one mode.
struct CameraMode {
  CameraSensor sensor = CameraSensor::depth;
  int width = 0, height = 0;
  double rate_hz = 0;
  int bytes_per_pixel = 0;  // depth: 2 (uint16 mm, 0 = none); colour: 3 (R, G, B)
  double horizontal_fov_rad = 0, vertical_fov_rad = 0;  // of a centred pinhole with the camera's focal lengths
  int max_depth_mm = 0;     // depth only: above every value the camera gives
  std::size_t frameBytes() const { return static_cast<std::size_t>(width) * height * bytes_per_pixel; }
};

// A frame's header as the device stamps it: its index from 1 (gaps are frames lost) and its capture time on the
// camera's clock (microseconds).
struct FrameStamp {
  int frame_index = 0;
  std::uint64_t timestamp_us = 0;
};

// Fills a frame buffer of the sensor's frameBytes() and stamps it; the driver hands the buffer to OpenNI2.
using FrameFill = std::function<FrameStamp(std::uint8_t* out)>;
using FrameSink = std::function<void(CameraSensor sensor, const FrameFill& fill)>;

// A device property of the driver's (in OpenNI2's private range, as vendors' are): why the camera stopped before
// its last frame, as text (char[512], empty when it did not).
constexpr int kCameraFailureProperty = 0x48500001;

class VirtualCamera {
 public:
  virtual ~VirtualCamera() = default;
  virtual const std::string& uri() const = 0;
  virtual const std::vector<CameraMode>& modes() const = 0;
  const CameraMode* mode(CameraSensor sensor) const;  // nullptr when the camera has no such sensor

  // Manual pace (a frame per request, in time order, none lost): OpenNI2 asks through tryManualTrigger whenever a
  // reader waits with no frame pending. Otherwise the camera runs on its own clock (realtime: SimCamera).
  virtual bool manual() const = 0;
  enum class Step { produced, waiting, unplugged, ended };
  // Gives the next frame of the started sensors to `sink` (produced), or none yet (waiting: stalled), or none
  // ever again from this opening (unplugged: the driver reports the camera gone; ended: a recording's last frame).
  virtual Step manualStep(const std::vector<CameraSensor>& started, const FrameSink& sink) = 0;
  // Whether the camera can be opened now (an unplugged camera not back yet: no).
  virtual bool pluggedIn() const { return true; }
  virtual void noteUnplugged() {}
  virtual void startClock() {}
  virtual std::string failure() const { return {}; }
};

// Cameras by URI, alive as long as the driver (a scenario takes seconds to load: opened once). Throws
// InvalidInput for a URI of neither scheme, or what the camera's constructor throws.
bool isVirtualCameraUri(const std::string& uri);
std::shared_ptr<VirtualCamera> virtualCameraFor(const std::string& uri);
void releaseVirtualCameras();

}  // namespace hipnav::devices::openni2
