// The simulator's depth camera (and a recording's frames) as an OpenNI2 device: a driver plugin (libHipnavSim.so.0)
// that libOpenNI2 loads from its Drivers folder, serving a VirtualCamera's frames through OpenNI2's OniDriverAPI
// (Driver/OniDriverAPI.h of libopenni2-dev 2.2.0.33). Followed: the API's header and OpenNI2's own drivers as examples of its contract
// (structureio/OpenNI2 ca2cdcf: Source/Drivers/DummyDevice/DummyDevice.cpp for the device and stream classes,
// Source/Drivers/OniFile/PlayerDevice.cpp for tryManualTrigger's one frame per request); docs/notes/openni2-driver.md
// has what the core expects of a driver and where. No exception may cross into libOpenNI2: each entry point catches.
#include <algorithm>
#include <array>
#include <atomic>
#include <condition_variable>
#include <cstring>
#include <exception>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

// ONI_EXPORT_DRIVER allocates with OpenNI2's internal XnLib macros, which libopenni2-dev does not ship.
#define XN_NEW(type, arg) new type(arg)
#define XN_DELETE(p) delete (p)
#include <Driver/OniDriverAPI.h>

#include "devices/openni2/sim_driver/sim_camera.h"
#include "devices/openni2/sim_driver/virtual_camera.h"

namespace hipnav::devices::openni2 {
namespace {

using oni::driver::DeviceBase;
using oni::driver::DriverBase;
using oni::driver::StreamBase;

class SimDevice;

OniVideoMode videoModeOf(const CameraMode& mode) {
  OniVideoMode video{};
  video.pixelFormat = mode.sensor == CameraSensor::depth ? ONI_PIXEL_FORMAT_DEPTH_1_MM : ONI_PIXEL_FORMAT_RGB888;
  video.resolutionX = mode.width;
  video.resolutionY = mode.height;
  video.fps = static_cast<int>(mode.rate_hz + 0.5);
  return video;
}

template <typename T>
OniStatus answer(void* data, int* size, const T& value) {
  if (*size != static_cast<int>(sizeof(T))) return ONI_STATUS_BAD_PARAMETER;
  std::memcpy(data, &value, sizeof(T));
  return ONI_STATUS_OK;
}

// One sensor's stream. Realtime: a thread renders each frame at its time on the camera's clock and loses the ones it
// is a frame period late for (their indices skipped). Manual: the device renders on request (tryManualTrigger).
class SimStream : public StreamBase {
 public:
  SimStream(SimDevice& device, std::shared_ptr<VirtualCamera> camera, const CameraMode& mode)
      : device_(device), camera_(std::move(camera)), mode_(mode), video_(videoModeOf(mode)) {}
  ~SimStream() override { stop(); }

  CameraSensor sensor() const { return mode_.sensor; }
  bool started() const { return started_; }

  OniStatus start() override;
  void stop() override {
    {
      std::lock_guard lock(mutex_);
      started_ = false;
    }
    wake_.notify_all();
    // The core destroys the stream right after stop: the thread is joined, unless this is it (a reader that closes
    // the device from its disconnection listener, which this thread's unplug calls).
    if (thread_.joinable()) std::this_thread::get_id() == thread_.get_id() ? thread_.detach() : thread_.join();
  }
  int getRequiredFrameSize() override { return static_cast<int>(mode_.frameBytes()); }

  OniBool isPropertySupported(int id) override {
    switch (id) {
      case ONI_STREAM_PROPERTY_VIDEO_MODE:
      case ONI_STREAM_PROPERTY_CROPPING:
      case ONI_STREAM_PROPERTY_HORIZONTAL_FOV:
      case ONI_STREAM_PROPERTY_VERTICAL_FOV:
      case ONI_STREAM_PROPERTY_STRIDE:
      case ONI_STREAM_PROPERTY_MIRRORING: return TRUE;
      case ONI_STREAM_PROPERTY_MAX_VALUE:
      case ONI_STREAM_PROPERTY_MIN_VALUE: return mode_.sensor == CameraSensor::depth;
      default: return FALSE;
    }
  }
  OniStatus getProperty(int id, void* data, int* size) override {
    switch (id) {
      case ONI_STREAM_PROPERTY_VIDEO_MODE: return answer(data, size, video_);
      // Answered although the camera never crops: OpenNI2 2.2's recorder omits the cropping of a stream that does
      // not, and its player then drops every frame of the file (docs/notes/openni2-driver.md, defect 2).
      case ONI_STREAM_PROPERTY_CROPPING: return answer(data, size, OniCropping{FALSE, 0, 0, mode_.width, mode_.height});
      case ONI_STREAM_PROPERTY_HORIZONTAL_FOV: return answer(data, size, static_cast<float>(mode_.horizontal_fov_rad));
      case ONI_STREAM_PROPERTY_VERTICAL_FOV: return answer(data, size, static_cast<float>(mode_.vertical_fov_rad));
      case ONI_STREAM_PROPERTY_STRIDE: return answer(data, size, mode_.width * mode_.bytes_per_pixel);
      case ONI_STREAM_PROPERTY_MIRRORING: return answer(data, size, OniBool(FALSE));
      case ONI_STREAM_PROPERTY_MAX_VALUE:
        return mode_.sensor == CameraSensor::depth ? answer(data, size, mode_.max_depth_mm) : ONI_STATUS_NOT_SUPPORTED;
      case ONI_STREAM_PROPERTY_MIN_VALUE:
        return mode_.sensor == CameraSensor::depth ? answer(data, size, 0) : ONI_STATUS_NOT_SUPPORTED;
      default: return ONI_STATUS_NOT_SUPPORTED;
    }
  }
  // The camera has one mode per sensor and never mirrors or crops: setting what it is succeeds (PCL sets the
  // mode and turns mirroring off on every device), anything else is refused.
  OniStatus setProperty(int id, const void* data, int size) override {
    if (id == ONI_STREAM_PROPERTY_VIDEO_MODE && size == sizeof(OniVideoMode)) {
      const auto* asked = static_cast<const OniVideoMode*>(data);
      return asked->pixelFormat == video_.pixelFormat && asked->resolutionX == video_.resolutionX &&
                     asked->resolutionY == video_.resolutionY && asked->fps == video_.fps
                 ? ONI_STATUS_OK
                 : ONI_STATUS_NOT_SUPPORTED;
    }
    if (id == ONI_STREAM_PROPERTY_MIRRORING && size == sizeof(OniBool))
      return *static_cast<const OniBool*>(data) ? ONI_STATUS_NOT_SUPPORTED : ONI_STATUS_OK;
    if (id == ONI_STREAM_PROPERTY_CROPPING && size == sizeof(OniCropping))
      return static_cast<const OniCropping*>(data)->enabled ? ONI_STATUS_NOT_SUPPORTED : ONI_STATUS_OK;
    return ONI_STATUS_NOT_SUPPORTED;
  }

  // Fills a frame of the core's pool and hands it over.
  void produce(const FrameFill& fill) {
    OniFrame* frame = getServices().acquireFrame();
    if (!frame) return;  // the pool is exhausted: the frame is lost, as a real camera's
    const FrameStamp stamp = fill(static_cast<std::uint8_t*>(frame->data));
    frame->dataSize = static_cast<int>(mode_.frameBytes());
    frame->sensorType = mode_.sensor == CameraSensor::depth ? ONI_SENSOR_DEPTH : ONI_SENSOR_COLOR;
    frame->timestamp = stamp.timestamp_us;
    frame->frameIndex = stamp.frame_index;
    frame->width = mode_.width;
    frame->height = mode_.height;
    frame->videoMode = video_;
    frame->croppingEnabled = FALSE;
    frame->cropOriginX = frame->cropOriginY = 0;
    frame->stride = mode_.width * mode_.bytes_per_pixel;
    raiseNewFrame(frame);
    getServices().releaseFrame(frame);
  }

 private:
  void runRealtime();

  SimDevice& device_;
  std::shared_ptr<VirtualCamera> camera_;
  CameraMode mode_;
  OniVideoMode video_;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool started_ = false;
  std::thread thread_;
};

class SimDriver;

class SimDevice : public DeviceBase {
 public:
  SimDevice(SimDriver& driver, std::shared_ptr<VirtualCamera> camera) : driver_(driver), camera_(std::move(camera)) {
    for (const auto& mode : camera_->modes()) video_modes_.push_back(videoModeOf(mode));
    for (std::size_t i = 0; i < camera_->modes().size(); ++i)
      sensors_.push_back({camera_->modes()[i].sensor == CameraSensor::depth ? ONI_SENSOR_DEPTH : ONI_SENSOR_COLOR, 1, &video_modes_[i]});
  }
  ~SimDevice() override {
    for (SimStream* stream : streams_) delete stream;
  }

  OniStatus getSensorInfoList(OniSensorInfo** infos, int* count) override {
    *infos = sensors_.data();
    *count = static_cast<int>(sensors_.size());
    return ONI_STATUS_OK;
  }
  StreamBase* createStream(OniSensorType type) override {
    const CameraSensor sensor = type == ONI_SENSOR_DEPTH ? CameraSensor::depth : CameraSensor::color;
    const CameraMode* mode = type == ONI_SENSOR_DEPTH || type == ONI_SENSOR_COLOR ? camera_->mode(sensor) : nullptr;
    if (!mode) return nullptr;
    std::lock_guard lock(mutex_);
    streams_.push_back(new SimStream(*this, camera_, *mode));
    return streams_.back();
  }
  void destroyStream(StreamBase* stream) override {
    std::lock_guard lock(mutex_);
    std::erase(streams_, stream);
    delete stream;
  }
  OniBool isPropertySupported(int id) override { return id == ONI_DEVICE_PROPERTY_IMAGE_REGISTRATION || id == kCameraFailureProperty; }
  OniStatus getProperty(int id, void* data, int* size) override {
    if (id == ONI_DEVICE_PROPERTY_IMAGE_REGISTRATION) return answer(data, size, ONI_IMAGE_REGISTRATION_OFF);
    if (id == kCameraFailureProperty) {
      std::array<char, 512> text{};
      const std::string failure = camera_->failure();
      std::memcpy(text.data(), failure.data(), std::min(failure.size(), text.size() - 1));
      return answer(data, size, text);
    }
    return ONI_STATUS_NOT_SUPPORTED;
  }

  // Manual pace: the next frame in simulated-time order of the started streams, when the reader has taken the last
  // (the core asks only then).
  OniStatus tryManualTrigger() override;

  // The camera's streams reached its unplug time: it leaves OpenNI2's device list, as a camera pulled out does.
  void unplug();

 private:
  SimDriver& driver_;
  std::shared_ptr<VirtualCamera> camera_;
  std::vector<OniVideoMode> video_modes_;
  std::vector<OniSensorInfo> sensors_;
  std::mutex mutex_;
  std::vector<SimStream*> streams_;
  std::mutex trigger_mutex_;
  bool ended_ = false;
};

class SimDriver : public DriverBase {
 public:
  explicit SimDriver(OniDriverServices* services) : DriverBase(services) {}

  // Nothing is announced up front: a real camera stays the first device ("openni2"); ours is opened by its URI.
  OniStatus tryDevice(const char* uri) override {
    if (!uri || !isVirtualCameraUri(uri)) return ONI_STATUS_ERROR;
    try {
      const std::shared_ptr<VirtualCamera> camera = virtualCameraFor(uri);
      if (!camera->pluggedIn()) {
        getServices().errorLoggerAppend("%s: the simulated camera is unplugged", uri);
        return ONI_STATUS_NO_DEVICE;
      }
      announce(uri);
      return ONI_STATUS_OK;
    } catch (const std::exception& e) {
      getServices().errorLoggerAppend("%s", e.what());
      return ONI_STATUS_ERROR;
    }
  }
  DeviceBase* deviceOpen(const char* uri, const char* /*mode*/) override {
    try {
      const std::shared_ptr<VirtualCamera> camera = virtualCameraFor(uri);
      if (!camera->pluggedIn()) return nullptr;
      return new SimDevice(*this, camera);
    } catch (const std::exception& e) {
      getServices().errorLoggerAppend("%s", e.what());
      return nullptr;
    }
  }
  void deviceClose(DeviceBase* device) override { delete device; }
  void shutdown() override {
    {
      std::lock_guard lock(mutex_);
      for (auto& t : replugs_) t.request_stop();
    }
    replugs_.clear();  // joined
    releaseVirtualCameras();
  }

  // A recording's last frame was served: OpenNI2's end-of-file state, as its own file player reports it.
  void ended(const std::string& uri) {
    const OniDeviceInfo info = infoOf(uri);
    deviceStateChanged(&info, ONI_DEVICE_STATE_EOF);
  }
  // The camera went away: OpenNI2 is told, and when it comes back (replug_after) it is announced again, as a driver
  // announces a camera plugged in. (OpenNI2 keeps a closed camera's entry, so only an announcement opens it again.)
  void disconnected(const std::shared_ptr<VirtualCamera>& camera) {
    const std::string uri = camera->uri();
    {
      std::lock_guard lock(mutex_);
      if (announced_.erase(uri) == 0) return;
    }
    const OniDeviceInfo info = infoOf(uri);
    deviceDisconnected(&info);
    std::lock_guard lock(mutex_);
    replugs_.emplace_back([this, camera](std::stop_token stop) {
      while (!stop.stop_requested() && !camera->pluggedIn()) std::this_thread::sleep_for(std::chrono::milliseconds(5));
      if (!stop.stop_requested() && camera->pluggedIn()) announce(camera->uri());
    });
  }

 private:
  static OniDeviceInfo infoOf(const std::string& uri) {
    OniDeviceInfo info{};
    std::strncpy(info.uri, uri.c_str(), sizeof(info.uri) - 1);
    std::strncpy(info.vendor, "hipnav", sizeof(info.vendor) - 1);
    std::strncpy(info.name, "simulated depth camera", sizeof(info.name) - 1);
    return info;
  }
  void announce(const std::string& uri) {
    {
      std::lock_guard lock(mutex_);
      if (!announced_.insert(uri).second) return;
    }
    const OniDeviceInfo info = infoOf(uri);
    deviceConnected(&info);
  }

  std::mutex mutex_;
  std::set<std::string> announced_;
  std::vector<std::jthread> replugs_;
};

OniStatus SimStream::start() {
  std::lock_guard lock(mutex_);
  if (started_) return ONI_STATUS_OK;
  started_ = true;
  camera_->startClock();
  if (!camera_->manual()) thread_ = std::thread([this] { runRealtime(); });
  return ONI_STATUS_OK;
}

void SimStream::runRealtime() {
  auto* camera = dynamic_cast<SimCamera*>(camera_.get());  // only the simulator has a clock of its own
  if (!camera) return;
  try {
    const auto period = 1.0 / mode_.rate_hz;
    for (std::uint64_t sequence = camera->framesBefore(mode_.sensor, camera->wallTimeS());; ++sequence) {
      const double due = camera->frameTime(mode_.sensor, sequence);
      {
        std::unique_lock lock(mutex_);
        const auto wait = std::chrono::duration<double>(std::max(0.0, due - camera->wallTimeS()));
        if (wake_.wait_for(lock, wait, [this] { return !started_; })) return;
      }
      const SimCamera::Phase phase = camera->phaseAt(due);
      if (phase == SimCamera::Phase::unplugged) {
        device_.unplug();
        return;
      }
      if (phase == SimCamera::Phase::stalled || camera->wallTimeS() - due > period) continue;  // lost
      produce([camera, this, sequence](std::uint8_t* out) { return camera->render(mode_.sensor, sequence, out); });
    }
  } catch (const std::exception&) {
    // A frame that cannot be rendered: the stream stops, as a camera that failed (the reader sees it stall).
  }
}

OniStatus SimDevice::tryManualTrigger() {
  if (!camera_->manual()) return ONI_STATUS_OK;
  std::lock_guard trigger(trigger_mutex_);
  if (ended_) return ONI_STATUS_OK;
  std::vector<SimStream*> started;
  {
    std::lock_guard lock(mutex_);
    for (SimStream* s : streams_)
      if (s->started()) started.push_back(s);
  }
  std::vector<CameraSensor> sensors;
  for (SimStream* s : started) sensors.push_back(s->sensor());
  try {
    const auto step = camera_->manualStep(sensors, [&started](CameraSensor sensor, const FrameFill& fill) {
      for (SimStream* s : started)
        if (s->sensor() == sensor) return s->produce(fill);
    });
    if (step == VirtualCamera::Step::unplugged) unplug();
    if (step == VirtualCamera::Step::ended) {
      ended_ = true;
      driver_.ended(camera_->uri());
    }
  } catch (const std::exception&) {
    return ONI_STATUS_ERROR;
  }
  return ONI_STATUS_OK;
}

void SimDevice::unplug() {
  camera_->noteUnplugged();
  driver_.disconnected(camera_);
}

}  // namespace
}  // namespace hipnav::devices::openni2

ONI_EXPORT_DRIVER(hipnav::devices::openni2::SimDriver)
