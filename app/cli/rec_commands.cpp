// hipnav-cli rec info|export.
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>

#include "commands.h"
#include "devices/openni2/oni_file.h"
#include "session/export.h"
#include "session/recording.h"

namespace hipnav::cli {
namespace {

std::string megabytes(std::uint64_t bytes) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(1) << static_cast<double>(bytes) / 1e6 << " MB";
  return os.str();
}

// "raw", "delta16", "jpeg q90".
std::string codingName(const session::StreamCoding& coding) {
  return std::string(session::imageCodingName(coding.image)) +
         (coding.image == session::ImageCoding::jpeg ? " q" + std::to_string(coding.jpeg_quality) : "");
}

}  // namespace

int recInfo(const std::string& path, bool as_json) {
  const session::RecordingReader reader = session::RecordingReader::open(path);
  const double duration_s = static_cast<double>(reader.endTimeNs() - reader.startTimeNs()) * 1e-9;
  const auto& health = reader.health();
  if (as_json) {
    nlohmann::json streams = nlohmann::json::array();
    for (const auto& s : reader.streams())
      streams.push_back({{"name", s.info.name},
                         {"kind", sensors::streamKindName(s.info.kind)},
                         {"frames", s.frames},
                         {"rate_hz", s.measuredRateHz()},
                         {"nominal_rate_hz", s.info.nominal_rate_hz},
                         {"coding", codingName(s.coding)},
                         {"first_host_time_ns", s.first_host_time_ns},
                         {"last_host_time_ns", s.last_host_time_ns}});
    const nlohmann::json out = {{"file", path},
                                {"format_version", reader.formatVersion()},
                                {"metadata", nlohmann::json::parse(reader.metadataJson(), nullptr, false)},
                                {"duration_s", duration_s},
                                {"chunks", reader.chunkCount()},
                                {"raw_bytes", reader.rawBytes()},
                                {"stored_bytes", reader.storedBytes()},
                                {"closed_cleanly", health.closed_cleanly},
                                {"bytes_ignored", health.bytes_ignored},
                                {"warnings", health.warnings},
                                {"streams", streams}};
    std::cout << out.dump(2) << '\n';
    return kExitOk;
  }
  std::cout << "Recording " << path << " (format version " << reader.formatVersion() << ")\n"
            << std::fixed << std::setprecision(3) << "  duration   " << duration_s << " s\n"
            << "  size       " << megabytes(reader.storedBytes()) << " stored, " << megabytes(reader.rawBytes())
            << " raw, " << reader.chunkCount() << " chunks\n"
            << "  state      " << (health.closed_cleanly ? "closed cleanly" : "not closed cleanly (recovered)") << "\n"
            << "  metadata   " << reader.metadataJson() << "\n\n"
            << "  " << std::left << std::setw(16) << "stream" << std::setw(11) << "kind" << std::right
            << std::setw(9) << "frames" << std::setw(11) << "rate Hz" << std::setw(12) << "first s" << std::setw(12)
            << "last s" << "  coding" << '\n';
  for (const auto& s : reader.streams())
    std::cout << "  " << std::left << std::setw(16) << s.info.name << std::setw(11)
              << sensors::streamKindName(s.info.kind) << std::right << std::setw(9) << s.frames << std::setw(11)
              << std::setprecision(2) << s.measuredRateHz() << std::setw(12) << std::setprecision(3)
              << static_cast<double>(s.first_host_time_ns - reader.startTimeNs()) * 1e-9 << std::setw(12)
              << static_cast<double>(s.last_host_time_ns - reader.startTimeNs()) * 1e-9 << "  " << codingName(s.coding) << '\n';
  for (const auto& w : health.warnings) std::cout << "warning: " << w << '\n';
  return kExitOk;
}

void addRecordingCommands(CLI::App& app, Action& action) {
  CLI::App* rec = app.add_subcommand("rec", "Inspect and export session recordings");
  rec->require_subcommand(1);

  static std::string info_path;
  static bool info_json = false;
  CLI::App* info = rec->add_subcommand("info", "Streams, frame counts, rates, duration and any damage found");
  info->add_option("DIR", info_path, "Recording folder (or its session.hnrec)")->required();
  info->add_flag("--json", info_json, "Print JSON instead of text");
  info->callback([&action] { action = [] { return recInfo(info_path, info_json); }; });

  static std::string export_path, export_stream, export_out, export_oni;
  static devices::openni2::OniExportOptions oni_options;
  CLI::App* exp = rec->add_subcommand("export", "Write one stream as PNG/TIFF/PCD/CSV files, or the depth and colour streams as an OpenNI2 recording");
  exp->add_option("DIR", export_path, "Recording folder (or its session.hnrec)")->required();
  exp->add_option("--stream", export_stream, "Stream name (see rec info)");
  exp->add_option("--out", export_out, "Output folder");
  exp->add_option("--oni", export_oni, "Instead: the depth and colour streams into this .oni file, through OpenNI2's own Recorder");
  exp->add_option("--depth-stream", oni_options.depth_stream, "With --oni: the depth stream")->capture_default_str();
  exp->add_option("--color-stream", oni_options.color_stream, "With --oni: the colour stream")->capture_default_str();
  exp->add_flag("--lossy-color", oni_options.lossy_color, "With --oni: OpenNI2's JPEG for colour (default: raw RGB, lossless)");
  exp->callback([&action] {
    if (export_oni.empty() && (export_stream.empty() || export_out.empty()))
      throw CLI::ValidationError("rec export", "give --stream and --out (files), or --oni FILE");
    if (!export_oni.empty() && (!export_stream.empty() || !export_out.empty()))
      throw CLI::ValidationError("rec export", "--oni writes the depth and colour streams: no --stream or --out with it");
    action = [] {
      if (!export_oni.empty()) {
        const auto summary = devices::openni2::exportOni(export_path, export_oni, oni_options);
        std::cout << "exported";
        for (const auto& [stream, n] : summary.frames) std::cout << ' ' << n << " frames of '" << stream << "'";
        std::cout << " into " << export_oni << " (" << megabytes(summary.bytes) << ", OpenNI2's Recorder"
                  << (summary.padding_repaired ? "; its zero padding cut" : "") << ")\n";
        return kExitOk;
      }
      const session::ExportSummary summary = session::exportStream(export_path, export_stream, export_out);
      for (const auto& w : summary.warnings) std::cout << "warning: " << w << '\n';
      std::cout << "exported " << summary.frames << " frames of '" << export_stream << "' as " << summary.files
                << " files into " << export_out << '\n';
      return kExitOk;
    };
  });
}

}  // namespace hipnav::cli
