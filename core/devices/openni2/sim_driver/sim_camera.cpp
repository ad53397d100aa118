#include "devices/openni2/sim_driver/sim_camera.h"

#include <dlfcn.h>

#include <cmath>
#include <cstdlib>
#include <cstring>

#include "base/error.h"
#include "sim/operating_room.h"
#include "sim/scenario.h"

namespace hipnav::devices::openni2 {
namespace {

int hexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

// RFC 3986 percent-decoding (a path with spaces in a URI).
std::string percentDecoded(const std::string& text, const std::string& uri) {
  std::string out;
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text[i] != '%') {
      out += text[i];
      continue;
    }
    const int high = i + 2 < text.size() ? hexValue(text[i + 1]) : -1, low = high >= 0 ? hexValue(text[i + 2]) : -1;
    if (low < 0) throw InvalidInput(uri + ": '%' not followed by two hexadecimal digits");
    out += static_cast<char>(high * 16 + low);
    i += 2;
  }
  return out;
}

double secondsValue(const std::string& key, const std::string& value, const std::string& uri) {
  std::size_t used = 0;
  double x = 0;
  try {
    x = std::stod(value, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != value.size() || !std::isfinite(x) || x < 0)
    throw InvalidInput(uri + ": " + key + "=" + value + " is not a number of seconds >= 0");
  return x;
}

// The data folder beside this plugin: the build tree's checkout, or the installed share/hipnav relative to it.
std::filesystem::path defaultResources() {
  if (const char* value = std::getenv("HIPNAV_RESOURCE_DIR"); value && *value) return value;
  Dl_info info{};
  if (dladdr(reinterpret_cast<const void*>(&defaultResources), &info) == 0 || !info.dli_fname) return {};
  const std::filesystem::path self = std::filesystem::weakly_canonical(info.dli_fname);
  const auto relative = self.lexically_relative(std::filesystem::weakly_canonical(HIPNAV_BINARY_DIR));
  if (!relative.empty() && *relative.begin() != "..") return std::filesystem::path(HIPNAV_SOURCE_DIR) / "resources";
  return (self.parent_path() / HIPNAV_RESOURCES_FROM_DRIVER).lexically_normal();
}

int sensorIndex(CameraSensor sensor) { return sensor == CameraSensor::depth ? 0 : 1; }

}  // namespace

bool isSimCameraUri(const std::string& uri) { return uri.rfind(kSimUriScheme, 0) == 0; }

SimCameraUri parseSimCameraUri(const std::string& uri) {
  if (!isSimCameraUri(uri)) throw InvalidInput("'" + uri + "' is not a " + kSimUriScheme + " URI");
  SimCameraUri parsed;
  parsed.uri = uri;
  const std::string rest = uri.substr(std::strlen(kSimUriScheme));
  const std::size_t query = rest.find('?');
  parsed.scenario = percentDecoded(rest.substr(0, query), uri);
  if (parsed.scenario.empty() || !parsed.scenario.is_absolute())
    throw InvalidInput(uri + ": the scenario must be an absolute path (" + kSimUriScheme + "/path/to/scenario.json)");
  if (query == std::string::npos) return parsed;
  std::string keys = rest.substr(query + 1);
  for (std::size_t start = 0; start <= keys.size();) {
    const std::size_t end = std::min(keys.find('&', start), keys.size());
    const std::string item = keys.substr(start, end - start);
    start = end + 1;
    if (item.empty()) continue;
    const std::size_t equals = item.find('=');
    if (equals == std::string::npos) throw InvalidInput(uri + ": '" + item + "' is not key=value");
    const std::string key = item.substr(0, equals), value = percentDecoded(item.substr(equals + 1), uri);
    if (key == "pace") {
      if (value != "realtime" && value != "manual") throw InvalidInput(uri + ": pace=" + value + " is not realtime or manual");
      parsed.manual = value == "manual";
    } else if (key == "unplug_at") {
      parsed.unplug_at_s = secondsValue(key, value, uri);
    } else if (key == "replug_after") {
      parsed.replug_after_s = secondsValue(key, value, uri);
    } else if (key == "stall_at") {
      parsed.stall_at_s = secondsValue(key, value, uri);
    } else if (key == "stall_for") {
      parsed.stall_for_s = secondsValue(key, value, uri);
    } else if (key == "resources") {
      parsed.resources = value;
    } else {
      throw InvalidInput(uri + ": unknown key '" + key + "' (pace, unplug_at, replug_after, stall_at, stall_for, resources)");
    }
  }
  if (parsed.replug_after_s && !parsed.unplug_at_s) throw InvalidInput(uri + ": replug_after needs unplug_at");
  if (parsed.stall_for_s > 0 && !parsed.stall_at_s) throw InvalidInput(uri + ": stall_for needs stall_at");
  return parsed;
}

SimCamera::SimCamera(const SimCameraUri& uri) : uri_(uri) {
  const std::filesystem::path resources = uri.resources.empty() ? defaultResources() : uri.resources;
  sim::LoadedScenario loaded = sim::loadScenario(uri.scenario, resources);
  room_ = std::make_unique<sim::OperatingRoom>(std::move(loaded.scenario));
  modes_ = modesOf(*room_);
}

SimCamera::~SimCamera() = default;

std::vector<CameraMode> SimCamera::modesOf(const sim::OperatingRoom& room) {
  std::vector<CameraMode> list;
  const sim::Scenario& s = room.scenario();
  auto fov = [](const sensors::PinholeIntrinsics& k, CameraMode& mode) {
    // OpenNI2 states a camera by its fields of view alone: the sim's pinholes are centred ((w - 1) / 2), so the
    // angles carry the focal lengths.
    mode.horizontal_fov_rad = 2 * std::atan(k.width / (2 * k.fx));
    mode.vertical_fov_rad = 2 * std::atan(k.height / (2 * k.fy));
  };
  if (s.depth_camera.enabled) {
    const auto& k = room.depthIntrinsics();
    CameraMode mode{CameraSensor::depth, k.width, k.height, room.depthRateHz(), 2};
    fov(k, mode);
    mode.max_depth_mm = 10000;  // the Xtion's; the simulated one sees to 3.5 m
    list.push_back(mode);
  }
  if (s.color_camera.enabled) {
    const auto& k = room.colorIntrinsics();
    CameraMode mode{CameraSensor::color, k.width, k.height, room.colorRateHz(), 3};
    fov(k, mode);
    list.push_back(mode);
  }
  return list;
}

double SimCamera::frameTime(CameraSensor sensor, std::uint64_t sequence) const {
  const double rate = sensor == CameraSensor::depth ? room_->depthRateHz() : room_->colorRateHz();
  return static_cast<double>(sequence) / rate;  // as SimSource's streams (no offset)
}

std::uint64_t SimCamera::framesBefore(CameraSensor sensor, double t_s) const {
  const double rate = sensor == CameraSensor::depth ? room_->depthRateHz() : room_->colorRateHz();
  if (t_s <= 0) return 0;
  std::uint64_t n = static_cast<std::uint64_t>(std::ceil(t_s * rate));
  while (n > 0 && frameTime(sensor, n - 1) >= t_s) --n;  // exact at the boundary, whatever the rounding
  while (frameTime(sensor, n) < t_s) ++n;
  return n;
}

FrameStamp SimCamera::render(CameraSensor sensor, std::uint64_t sequence, std::uint8_t* out) {
  std::lock_guard lock(render_mutex_[sensorIndex(sensor)]);
  std::int64_t device_time_ns = 0;
  if (sensor == CameraSensor::depth) {
    const sensors::DepthFrame frame = room_->renderDepth(sequence);
    std::memcpy(out, frame.depth_mm.data.data(), frame.depth_mm.data.size() * sizeof(std::uint16_t));
    device_time_ns = frame.header.device_time_ns;
  } else {
    const sensors::ColorFrame frame = room_->renderColor(sequence);
    std::memcpy(out, frame.rgb.data.data(), frame.rgb.data.size());
    device_time_ns = frame.header.device_time_ns;
  }
  // The frame's own clock, in OpenNI2's microseconds (rounded: the simulator's is in nanoseconds).
  return {static_cast<int>(sequence + 1), static_cast<std::uint64_t>((device_time_ns + 500) / 1000)};
}

SimCamera::Phase SimCamera::phaseAt(double t_s) const {
  if (uri_.unplug_at_s && t_s >= *uri_.unplug_at_s && (!uri_.replug_after_s || t_s < *uri_.unplug_at_s + *uri_.replug_after_s))
    return Phase::unplugged;
  if (uri_.stall_at_s && t_s >= *uri_.stall_at_s && t_s < *uri_.stall_at_s + uri_.stall_for_s) return Phase::stalled;
  return Phase::streaming;
}

void SimCamera::startClock() {
  std::lock_guard lock(state_mutex_);
  if (!started_) started_ = std::chrono::steady_clock::now();
}

double SimCamera::wallTimeS() const {
  std::lock_guard lock(state_mutex_);
  return started_ ? std::chrono::duration<double>(std::chrono::steady_clock::now() - *started_).count() : 0.0;
}

void SimCamera::noteUnplugged() {
  std::lock_guard lock(state_mutex_);
  if (unplugged_at_) return;
  unplugged_at_ = std::chrono::steady_clock::now();
  const double resume = uri_.replug_after_s ? *uri_.unplug_at_s + *uri_.replug_after_s : INFINITY;
  for (const CameraSensor sensor : {CameraSensor::depth, CameraSensor::color})
    manual_next_[sensorIndex(sensor)] = std::isfinite(resume) ? framesBefore(sensor, resume) : UINT64_MAX / 2;
}

bool SimCamera::pluggedIn() const {
  std::lock_guard lock(state_mutex_);
  if (!unplugged_at_) return true;
  if (!uri_.replug_after_s) return false;
  return std::chrono::steady_clock::now() - *unplugged_at_ >= std::chrono::duration<double>(*uri_.replug_after_s);
}

std::uint64_t SimCamera::manualNext(CameraSensor sensor) const {
  std::lock_guard lock(state_mutex_);
  return manual_next_[sensorIndex(sensor)];
}

std::uint64_t SimCamera::takeManualNext(CameraSensor sensor) {
  std::lock_guard lock(state_mutex_);
  return manual_next_[sensorIndex(sensor)]++;
}

VirtualCamera::Step SimCamera::manualStep(const std::vector<CameraSensor>& started, const FrameSink& sink) {
  if (started.empty()) return Step::waiting;
  CameraSensor next = started.front();
  double due = INFINITY;
  for (const CameraSensor sensor : started)  // the earliest frame; on a tie the first started (depth), as SimSource
    if (const double t = frameTime(sensor, manualNext(sensor)); t < due) next = sensor, due = t;
  switch (phaseAt(due)) {
    case Phase::unplugged: return Step::unplugged;
    case Phase::stalled: {
      // Nothing until stall_for has passed on the wall clock; then the stalled span's frames are lost.
      const auto now = std::chrono::steady_clock::now();
      {
        std::lock_guard lock(state_mutex_);
        if (!stall_began_) stall_began_ = now;
        if (now - *stall_began_ < std::chrono::duration<double>(uri_.stall_for_s)) return Step::waiting;
      }
      for (const CameraSensor sensor : started)
        while (phaseAt(frameTime(sensor, manualNext(sensor))) == Phase::stalled) takeManualNext(sensor);
      return Step::waiting;
    }
    case Phase::streaming: break;
  }
  const std::uint64_t sequence = takeManualNext(next);
  sink(next, [this, next, sequence](std::uint8_t* out) { return render(next, sequence, out); });
  return Step::produced;
}

}  // namespace hipnav::devices::openni2
