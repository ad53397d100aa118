// The simulator's depth camera (and its colour camera) as a device the OpenNI2 driver plugin serves
// (virtual_camera.h). A camera is named by a URI,
//   hipnav-sim:///absolute/path/scenario.json[?key=value&...]
// keys: pace=realtime|manual (realtime: frames at the scenario's rates on the wall clock, a late one lost as a real
// camera's; manual: one frame per request in simulated-time order, none lost, as OpenNI2's own player at speed -1),
// unplug_at=S (the camera disconnects when the scenario reaches S s), replug_after=S (and comes back S s of wall
// time later; never by default), stall_at=S and stall_for=S (no frames from S s on for that long: a stalled USB
// stream, the camera still connected), resources=DIR (the scenario's data folder; default HIPNAV_RESOURCE_DIR or
// the one beside the plugin). docs/openni2.md.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "devices/openni2/sim_driver/virtual_camera.h"

namespace hipnav::sim {
class OperatingRoom;
}

namespace hipnav::devices::openni2 {

constexpr const char* kSimUriScheme = "hipnav-sim://";

struct SimCameraUri {
  std::string uri;  // as given: the device's identity
  std::filesystem::path scenario;
  bool manual = false;
  std::optional<double> unplug_at_s;
  std::optional<double> replug_after_s;
  std::optional<double> stall_at_s;
  double stall_for_s = 0;
  std::filesystem::path resources;  // empty: the default
};
bool isSimCameraUri(const std::string& uri);
// Throws InvalidInput naming the key or value that is wrong.
SimCameraUri parseSimCameraUri(const std::string& uri);

// One simulated camera: the scenario's room, shared by every opening of its URI (the camera's clock and state go on
// across a reconnection, as a real camera's do). Thread-safe: the two sensors render concurrently.
class SimCamera final : public VirtualCamera {
 public:
  explicit SimCamera(const SimCameraUri& uri);  // loads the scenario; throws FileError / FormatError / InvalidInput
  ~SimCamera() override;
  const SimCameraUri& parsedUri() const { return uri_; }
  const std::string& uri() const override { return uri_.uri; }
  const std::vector<CameraMode>& modes() const override { return modes_; }  // the sensors the scenario enables
  bool manual() const override { return uri_.manual; }
  Step manualStep(const std::vector<CameraSensor>& started, const FrameSink& sink) override;

  // The simulated time of frame `sequence` (0-based) and the number of frames before `t_s`.
  double frameTime(CameraSensor sensor, std::uint64_t sequence) const;
  std::uint64_t framesBefore(CameraSensor sensor, double t_s) const;
  // Renders frame `sequence` of a sensor into `out` (frameBytes() long): bit for bit what OperatingRoom renders.
  FrameStamp render(CameraSensor sensor, std::uint64_t sequence, std::uint8_t* out);

  // Where the camera is in its fault script at simulated time t: a frame due then is produced only when
  // `streaming`; none is while unplugged (from unplug_at until replug_after later, or for good) or stalled.
  enum class Phase { streaming, stalled, unplugged };
  Phase phaseAt(double t_s) const;
  // The camera's clock: started by the first stream to start (realtime: simulated time = wall time since then).
  void startClock() override;
  double wallTimeS() const;
  // Records that the camera went away (a stream reached unplug_at); it may be opened again once replug_after has
  // passed on the wall clock, its streams going on at the first frame after the unplugged span.
  void noteUnplugged() override;
  bool pluggedIn() const override;

 private:
  // Manual pace: each sensor's next frame, kept across openings (after an unplug, the first after the unplugged
  // span); take returns it and moves on.
  std::uint64_t manualNext(CameraSensor sensor) const;
  std::uint64_t takeManualNext(CameraSensor sensor);
  static std::vector<CameraMode> modesOf(const sim::OperatingRoom& room);

  SimCameraUri uri_;
  std::unique_ptr<sim::OperatingRoom> room_;
  std::vector<CameraMode> modes_;
  std::mutex render_mutex_[2];  // one stream's frames render one at a time (OperatingRoom's rule)
  mutable std::mutex state_mutex_;
  std::optional<std::chrono::steady_clock::time_point> started_;
  std::optional<std::chrono::steady_clock::time_point> unplugged_at_;
  std::uint64_t manual_next_[2] = {0, 0};
  std::optional<std::chrono::steady_clock::time_point> stall_began_;  // manual pace: the wall clock's stall
};

}  // namespace hipnav::devices::openni2
