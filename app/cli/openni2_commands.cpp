// hipnav-cli devices (what OpenNI2 sees), rec capture of an OpenNI2 camera and rec import of an .oni file
// (docs/openni2.md; rec export --oni is in rec_commands.cpp).
#include <chrono>
#include <csignal>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>

#include "base/error.h"
#include "commands.h"
#include "devices/openni2/oni_file.h"
#include "devices/openni2/openni2_library.h"
#include "devices/openni2/source.h"
#include "geometry/pose_json.h"
#include "session/recording.h"

namespace hipnav::cli {
namespace openni2 = devices::openni2;
namespace {

volatile std::sig_atomic_t interrupted = 0;

std::optional<openni2::DepthCameraCalibration> calibrationFrom(const std::string& file) {
  if (file.empty()) return std::nullopt;
  return openni2::loadDepthCameraCalibration(file);
}

int runDevices() {
  std::cout << "OpenNI2 drivers (" << openni2::openni2DriverFolder().string() << "):";
  for (const auto& name : openni2::openni2Drivers()) std::cout << ' ' << name;
  std::cout << '\n';
  if (!openni2::simulatorDriverAvailable())
    std::cout << "  the simulator's camera (hipnav-sim://) is not available: libHipnavSim.so.0 is not in that folder, or "
                 "/etc/openni2/OpenNI.ini names another (docs/openni2.md)\n";
  const auto devices = openni2::listOpenni2Devices();
  if (devices.empty()) std::cout << "no OpenNI2 camera connected (the simulator's opens by its URI: openni2:hipnav-sim:///path/scenario.json)\n";
  for (const auto& d : devices)
    std::cout << "  " << d.uri << "  " << d.vendor << ' ' << d.name << std::hex << std::setfill('0') << "  (USB " << std::setw(4)
              << d.usb_vendor_id << ':' << std::setw(4) << d.usb_product_id << std::dec << std::setfill(' ') << ")\n";
  return kExitOk;
}

// The recording's metadata: the camera, its intrinsics, and the depth path's rig calibration as far as known.
std::string captureMetadata(const openni2::Openni2DeviceInfo& info, const std::string& spec) {
  nlohmann::json metadata = {{"source", "hipnav-cli rec capture"}, {"device", spec}, {"device_uri", info.uri},
                             {"device_name", info.vendor + " " + info.name}, {"depth_registered_to_color", info.depth_registered_to_color}};
  if (info.depth_intrinsics) metadata["depth_intrinsics"] = openni2::intrinsicsJson(*info.depth_intrinsics);
  if (info.color_intrinsics) metadata["color_intrinsics"] = openni2::intrinsicsJson(*info.color_intrinsics);
  if (info.cam_from_cam_rgb) metadata["calibration"] = {{"cam_from_cam_rgb", geometry::rowMajorJson(*info.cam_from_cam_rgb)}};
  return metadata.dump();
}

}  // namespace

int runOpenni2Capture(const std::string& spec, const std::string& out, double duration_s, double stall_ms, const std::string& calibration,
                      int color_jpeg_quality) {
  openni2::Openni2SourceOptions options = openni2::parseOpenni2Spec(spec);
  options.stall_s = stall_ms * 1e-3;
  options.calibration = calibrationFrom(calibration);
  openni2::Openni2Source source(options);
  session::RecordingOptions recording;
  recording.color_jpeg_quality = color_jpeg_quality;
  recording.metadata_json = captureMetadata(source.deviceInfo(), spec);
  session::RecordingWriter writer(out, recording);
  for (const auto& stream : source.streams()) writer.addStream(stream);
  // A deep queue: the writer compresses in the background, so the queue only covers a slow disk's moments.
  auto queue = source.subscribeAll(256, sensors::Overflow::drop_oldest);
  source.start();
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(duration_s);
  std::uint64_t frames = 0;
  interrupted = 0;
  std::signal(SIGINT, [](int) { interrupted = 1; });
  while (!interrupted && std::chrono::steady_clock::now() < end) {
    if (auto item = queue->pop(std::chrono::milliseconds(50))) frames += writer.append(item->stream, *item->frame);
    else if (queue->closed() && queue->size() == 0) break;  // a file's last frame
  }
  std::signal(SIGINT, SIG_DFL);
  source.stop();
  writer.close();
  std::cout << "rec capture: " << frames << " frames from " << spec << " into " << out << " (";
  bool first = true;
  for (const auto& s : source.statuses()) {
    const sensors::StreamStatistics statistics = source.statistics(s.name.substr(s.name.find(' ') + 1));
    std::cout << (first ? "" : "; ") << s.name << ' ' << s.frames << " frames, " << s.dropped << " dropped by the device, "
              << statistics.dropped << " by the recorder's queue, " << s.openings << " opening" << (s.openings == 1 ? "" : "s")
              << "; status " << s.status;
    first = false;
  }
  std::cout << ")\n";
  if (source.state() == sensors::SourceState::failed) throw Error(spec + ": " + source.failureMessage());
  return kExitOk;
}

void addOpenni2Commands(CLI::App& app, Action& action) {
  CLI::App* d = app.add_subcommand("devices", "The depth cameras OpenNI2 sees, and the drivers it loads");
  d->callback([&action] { action = [] { return runDevices(); }; });

  CLI::App* rec = app.get_subcommand("rec");
  static std::string import_file, import_out, import_calibration;
  CLI::App* i = rec->add_subcommand("import", "Read an OpenNI2 recording (.oni) into a hipnav recording, every frame");
  i->add_option("FILE", import_file, "The .oni file (recorded by OpenNI2, NiViewer, PCL's OpenNI2 grabber or rec export --oni)")->required();
  i->add_option("--out", import_out, "Output recording folder (must not hold a recording)")->required();
  i->add_option("--camera-calibration", import_calibration, "The camera's intrinsics (hipnav-depth-camera-calibration, docs/openni2.md); default: the file's fields of view");
  i->callback([&action] {
    action = [] {
      const openni2::OniImportSummary summary = openni2::importOni(import_file, import_out, calibrationFrom(import_calibration));
      for (const auto& w : summary.warnings) std::cout << "warning: " << w << '\n';
      std::cout << "rec import: " << import_file << " (" << summary.device << ") into " << import_out << ":";
      for (const auto& [stream, n] : summary.frames) std::cout << ' ' << n << ' ' << stream;
      std::cout << " frames\n";
      return kExitOk;
    };
  });
}

}  // namespace hipnav::cli
