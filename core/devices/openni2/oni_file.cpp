// .oni export through OpenNI2's Recorder and import through its player. The Recorder takes frames from the streams'
// callbacks, so it records every frame the hipnav-rec:// camera gives; that camera gives one per waitForAnyStream
// (manual pace), so the export runs as fast as the Recorder compresses, never dropping one. Followed: OpenNI.h's
// Recorder and PlaybackControl, and Source/Core/OniRecorder.cpp (structureio/OpenNI2 ca2cdcf) for what destroy()
// writes; docs/notes/openni2-driver.md for the defects worked around.
#include "devices/openni2/oni_file.h"

#include <OpenNI.h>
#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <cstring>
#include <fstream>
#include <mutex>
#include <vector>

#include <nlohmann/json.hpp>

#include "base/error.h"
#include "geometry/pose_json.h"
#include "devices/openni2/openni2_library.h"
#include "devices/openni2/sim_driver/recording_camera.h"
#include "devices/openni2/sim_driver/virtual_camera.h"
#include "session/recording.h"

namespace hipnav::devices::openni2 {
namespace {

// OpenNI2's player refuses a record larger than a 1600x1200 RGB frame (OniFile/PlayerNode.cpp:67-71).
constexpr std::size_t kMaxPlayableFrameBytes = 1600u * 1200u * 3u;
constexpr std::uint32_t kRecordMagic = 0x0052494E;  // "NIR\0"
constexpr std::uint32_t kEndRecordType = 0x0B;
constexpr std::size_t kRecordHeaderBytes = 28;

struct Openni2Use {
  Openni2Use() { acquireOpenni2(); }
  ~Openni2Use() { releaseOpenni2(); }
  Openni2Use(const Openni2Use&) = delete;
  Openni2Use& operator=(const Openni2Use&) = delete;
};

void require(openni::Status status, const std::string& what) {
  if (status == openni::STATUS_OK) return;
  const std::string extended = openni::OpenNI::getExtendedError();
  throw Error(what + " (OpenNI2 status " + std::to_string(int(status)) + (extended.empty() ? "" : ": " + extended) + ")");
}

std::filesystem::path recordingFolder(const std::filesystem::path& recording) {
  const std::filesystem::path absolute = std::filesystem::absolute(recording);
  return absolute.filename() == session::kRecordingFileName ? absolute.parent_path() : absolute;
}

std::string cameraFailure(openni::Device& device) {
  std::array<char, 512> text{};
  int size = int(text.size());
  if (device.getProperty(kCameraFailureProperty, text.data(), &size) != openni::STATUS_OK) return {};
  return std::string(text.data(), strnlen(text.data(), text.size()));
}

}  // namespace

bool repairOniPadding(const std::filesystem::path& oni) {
  std::error_code error;
  const std::uintmax_t size = std::filesystem::file_size(oni, error);
  if (error) throw FileError(oni.string(), "cannot read its size: " + error.message());
  if (size < 2 * (24 + kRecordHeaderBytes) || size % 2 != 0) return false;
  // The Recorder asked for a file of X bytes, got 2X, and wrote its END record (type 0x0B, no payload) at X: the
  // record at the middle, nothing but zeros after it.
  const std::uintmax_t written = size / 2 + kRecordHeaderBytes;
  std::ifstream in(oni, std::ios::binary);
  std::array<char, kRecordHeaderBytes> end{};
  in.seekg(std::streamoff(size / 2));
  if (!in.read(end.data(), end.size())) return false;
  std::uint32_t magic = 0, type = 0;
  std::memcpy(&magic, end.data(), 4);
  std::memcpy(&type, end.data() + 4, 4);
  if (magic != kRecordMagic || type != kEndRecordType) return false;
  std::vector<char> rest(1 << 16);
  for (std::uintmax_t left = size - written; left > 0;) {
    const std::size_t n = std::size_t(std::min<std::uintmax_t>(left, rest.size()));
    if (!in.read(rest.data(), std::streamsize(n))) return false;
    for (std::size_t i = 0; i < n; ++i)
      if (rest[i] != 0) return false;
    left -= n;
  }
  in.close();
  std::filesystem::resize_file(oni, written, error);
  if (error) throw FileError(oni.string(), "cannot cut OpenNI2's zero padding: " + error.message());
  return true;
}

OniExportSummary exportOni(const std::filesystem::path& recording, const std::filesystem::path& oni, const OniExportOptions& options) {
  // One export at a time: OpenNI2's depth codec compresses through one static table (XnStreamCompression.cpp).
  static std::mutex one_recorder;
  std::lock_guard lock(one_recorder);
  if (std::filesystem::exists(oni)) throw FileError(oni.string(), "exists (an export replaces nothing)");
  const std::filesystem::path folder = recordingFolder(recording);
  std::map<std::string, std::uint64_t> expected;
  {
    session::RecordingReader probe = session::RecordingReader::open(folder);
    for (const auto& s : probe.streams())
      if (s.info.name == options.depth_stream || s.info.name == options.color_stream) expected[s.info.name] = s.frames;
  }
  Openni2Use library;
  const std::string uri = std::string(kRecordingUriScheme) + folder.string() + "?depth=" + options.depth_stream + "&color=" + options.color_stream;
  openni::Device device;
  require(device.open(uri.c_str()), folder.string() + ": cannot serve it to OpenNI2");
  struct Stream {
    std::string name;
    openni::VideoStream video;
  };
  std::vector<std::unique_ptr<Stream>> streams;
  for (const auto& [sensor, name] : {std::pair{openni::SENSOR_DEPTH, options.depth_stream}, std::pair{openni::SENSOR_COLOR, options.color_stream}}) {
    if (!device.hasSensor(sensor)) continue;
    streams.push_back(std::make_unique<Stream>());
    streams.back()->name = name;
    require(streams.back()->video.create(device, sensor), folder.string() + ": stream '" + name + "'");
    const openni::VideoMode mode = streams.back()->video.getVideoMode();
    const std::size_t bytes = std::size_t(mode.getResolutionX()) * mode.getResolutionY() * (sensor == openni::SENSOR_DEPTH ? 2 : 3);
    if (bytes > kMaxPlayableFrameBytes)
      throw Error(folder.string() + ": stream '" + name + "' has " + std::to_string(mode.getResolutionX()) + "x" +
                  std::to_string(mode.getResolutionY()) + " frames; OpenNI2's player refuses frames over 1600x1200 RGB");
  }
  const std::filesystem::path part = oni.string() + ".part";
  std::filesystem::remove(part);
  auto fail = [&](const std::string& message) {
    for (auto& s : streams) s->video.destroy();
    device.close();
    std::filesystem::remove(part);
    throw Error(message);
  };
  std::uint64_t read = 0, total = 0;
  OniExportSummary summary;
  {
    openni::Recorder recorder;
    require(recorder.create(part.c_str()), oni.string() + ": cannot create it");
    for (auto& s : streams) require(recorder.attach(s->video, options.lossy_color && s->name == options.color_stream), "cannot record '" + s->name + "'");
    for (auto& s : streams) require(s->video.start(), "cannot start '" + s->name + "'");
    require(recorder.start(), oni.string() + ": the Recorder does not start");
    std::vector<openni::VideoStream*> waiting;
    for (auto& s : streams) {
      waiting.push_back(&s->video);
      total += expected[s->name];
    }
    // The camera gives a frame per wait; one that has stopped (a frame .oni cannot hold) says why, else a wait
    // without a frame for 5 s ends the export.
    for (int idle_ms = 0; read < total && idle_ms < 5000;) {
      int ready = -1;
      if (openni::OpenNI::waitForAnyStream(waiting.data(), int(waiting.size()), &ready, 100) != openni::STATUS_OK) {
        idle_ms += 100;
        if (!cameraFailure(device).empty()) break;
        continue;
      }
      idle_ms = 0;
      openni::VideoFrameRef frame;
      if (waiting[std::size_t(ready)]->readFrame(&frame) != openni::STATUS_OK) break;
      ++summary.frames[streams[std::size_t(ready)]->name];
      ++read;
    }
    recorder.stop();
    for (auto& s : streams) s->video.stop();
    recorder.destroy();  // writes the seek tables and the END record
  }
  if (const std::string failure = cameraFailure(device); !failure.empty()) fail(folder.string() + ": " + failure);
  if (read < total)
    fail(folder.string() + ": OpenNI2 took " + std::to_string(read) + " of its " + std::to_string(total) + " depth and colour frames");
  for (auto& s : streams) s->video.destroy();
  device.close();
  summary.padding_repaired = repairOniPadding(part);
  std::filesystem::rename(part, oni);
  summary.bytes = std::filesystem::file_size(oni);
  return summary;
}

OniImportSummary importOni(const std::filesystem::path& oni, const std::filesystem::path& out,
                           const std::optional<DepthCameraCalibration>& calibration) {
  if (!std::filesystem::is_regular_file(oni)) throw FileError(oni.string(), "no such file");
  Openni2SourceOptions options;
  options.uri = std::filesystem::absolute(oni).string();
  options.paced = false;
  options.calibration = calibration;
  std::unique_ptr<Openni2Source> source;
  try {
    source = std::make_unique<Openni2Source>(options);
  } catch (const Error& e) {
    throw FileError(oni.string(), std::string("OpenNI2 cannot play it (not an .oni file, or damaged): ") + e.what());
  }
  const Openni2DeviceInfo info = source->deviceInfo();
  nlohmann::json metadata = {{"source", "hipnav-cli rec import"}, {"oni", std::filesystem::absolute(oni).string()}, {"device", info.name}};
  if (info.cam_from_cam_rgb) metadata["calibration"] = {{"cam_from_cam_rgb", geometry::rowMajorJson(*info.cam_from_cam_rgb)}};
  session::RecordingOptions recording;
  recording.metadata_json = metadata.dump();
  session::RecordingWriter writer(out, recording);
  for (const auto& stream : source->streams()) writer.addStream(stream);
  OniImportSummary summary;
  summary.device = info.name;
  auto queue = source->subscribeAll(16, sensors::Overflow::block);
  source->start();
  while (true) {
    auto item = queue->pop(std::chrono::seconds(1));
    if (!item) {
      if (queue->closed() && queue->size() == 0) break;
      continue;
    }
    writer.append(item->stream, *item->frame);
    ++summary.frames[item->stream];
  }
  source->stop();
  writer.close();
  if (source->state() == sensors::SourceState::failed) throw FileError(oni.string(), source->failureMessage());
  for (const auto& s : source->statuses())
    if (s.status != "finished") summary.warnings.push_back(oni.string() + ": " + s.name + " " + s.status + ": " + s.reason);
  if (summary.frames.empty()) throw FileError(oni.string(), "OpenNI2 played no frame of it");
  return summary;
}

}  // namespace hipnav::devices::openni2
