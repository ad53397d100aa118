// .oni files, OpenNI2's recordings, to and from hipnav recordings: written by OpenNI2's own Recorder (fed by the
// driver plugin's hipnav-rec:// camera) and read through OpenNI2's own player (Openni2Source on the file), so a
// session moves between hipnav and the OpenNI2/PCL tools labs use. OpenNI2's types stay in the .cpp.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "devices/openni2/source.h"

namespace hipnav::devices::openni2 {

struct OniExportOptions {
  std::string depth_stream = "depth";
  std::string color_stream = "color";
  bool lossy_color = false;  // OpenNI2's JPEG for the colour stream (default: raw RGB, lossless)
};

struct OniExportSummary {
  std::map<std::string, std::uint64_t> frames;  // per stream of the recording
  std::uint64_t bytes = 0;
  bool padding_repaired = false;  // the Recorder's file was twice its length (Debian 2.2's defect) and was cut
};

// Writes the recording's depth and colour streams into `oni` (replacing nothing: the file must not exist). The
// Recorder restarts each stream's timestamps at 0 and numbers its frames from 1 (docs/openni2.md). Throws Error
// naming the recording and the frame OpenNI2's format cannot hold (a colour frame over 1600x1200, a depth of
// 65535, times before the device clock's zero or not increasing); a failed export leaves no file.
OniExportSummary exportOni(const std::filesystem::path& recording, const std::filesystem::path& oni,
                           const OniExportOptions& options = {});

// Debian's OpenNI2 2.2 Recorder leaves every file twice as long as written, zeros after the END record
// (docs/notes/openni2-driver.md, defect 1): its END record at the middle, zeros after it. Cuts such a file after the
// record and returns true; a file without the defect is left alone (false).
bool repairOniPadding(const std::filesystem::path& oni);

struct OniImportSummary {
  std::map<std::string, std::uint64_t> frames;
  std::string device;  // the recorded device's name, as the file states it
  std::vector<std::string> warnings;  // a stream that ended before the file's frame count (what was read is kept)
};
// Plays `oni` through OpenNI2's player frame by frame (none dropped) into a new recording in `out`. Intrinsics
// from the file's fields of view unless `calibration` gives them. Throws Error / FileError: a file OpenNI2 cannot
// open (not an .oni, cut short), one that plays no frame.
OniImportSummary importOni(const std::filesystem::path& oni, const std::filesystem::path& out,
                           const std::optional<DepthCameraCalibration>& calibration = std::nullopt);

}  // namespace hipnav::devices::openni2
