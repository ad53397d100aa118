#include "devices/openni2/sim_driver/virtual_camera.h"

#include <map>
#include <mutex>

#include "base/error.h"
#include "devices/openni2/sim_driver/recording_camera.h"
#include "devices/openni2/sim_driver/sim_camera.h"

namespace hipnav::devices::openni2 {
namespace {
std::mutex cameras_mutex;
std::map<std::string, std::shared_ptr<VirtualCamera>> cameras;
}  // namespace

const CameraMode* VirtualCamera::mode(CameraSensor sensor) const {
  for (const auto& m : modes())
    if (m.sensor == sensor) return &m;
  return nullptr;
}

bool isVirtualCameraUri(const std::string& uri) { return isSimCameraUri(uri) || isRecordingCameraUri(uri); }

std::shared_ptr<VirtualCamera> virtualCameraFor(const std::string& uri) {
  std::lock_guard lock(cameras_mutex);
  if (const auto it = cameras.find(uri); it != cameras.end()) return it->second;
  std::shared_ptr<VirtualCamera> camera;
  if (isSimCameraUri(uri)) camera = std::make_shared<SimCamera>(parseSimCameraUri(uri));
  else if (isRecordingCameraUri(uri)) camera = std::make_shared<RecordingCamera>(uri);
  else throw InvalidInput("'" + uri + "' is neither a " + kSimUriScheme + " nor a " + kRecordingUriScheme + " URI");
  cameras[uri] = camera;
  return camera;
}

void releaseVirtualCameras() {
  std::lock_guard lock(cameras_mutex);
  cameras.clear();
}

}  // namespace hipnav::devices::openni2
