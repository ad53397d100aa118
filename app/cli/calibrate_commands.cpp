// hipnav-cli calibrate pivot (a tracked tool's tip from poses of it pivoting in a divot) and calibrate drill (the
// drill's tip and axis in its marker's frame, from a recording of it pivoting and spinning in a divot).
#include <charconv>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "base/error.h"
#include "commands.h"
#include "geometry/axis_calibration.h"
#include "geometry/pivot_calibration.h"
#include "model/ir_target.h"
#include "navigation/anchored_tracking.h"
#include "session/recording.h"

namespace hipnav::cli {
namespace {

// CSV of tracker_from_marker poses: a header, then per row 16 numbers (4x4 row-major, mm), optionally after a
// first `timestamp_ns` column.
std::vector<geometry::Rigid3> readPoseCsv(const std::string& file) {
  std::ifstream in(file);
  if (!in) throw FileError(file, "cannot open");
  std::string line;
  if (!std::getline(in, line)) throw FormatError(file, "line 1", "empty file (a header line is expected)");
  std::vector<std::string> header;
  {
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) header.push_back(cell);
  }
  const size_t skip = !header.empty() && header.front().find("time") != std::string::npos ? 1 : 0;
  if (header.size() != 16 + skip)
    throw FormatError(file, "line 1", "expected 16 matrix columns (m00..m33), optionally after a timestamp, found " +
                                          std::to_string(header.size()) + " columns");
  std::vector<geometry::Rigid3> poses;
  for (int line_no = 2; std::getline(in, line); ++line_no) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    std::array<double, 16> m{};
    std::stringstream ss(line);
    std::string cell;
    size_t column = 0, value = 0;
    while (std::getline(ss, cell, ',')) {
      if (column++ < skip) continue;
      if (value >= 16) throw FormatError(file, "line " + std::to_string(line_no), "more than " + std::to_string(16 + skip) + " columns");
      const char* begin = cell.data() + cell.find_first_not_of(' ');
      double v = 0;
      const auto [end, error] = std::from_chars(begin, cell.data() + cell.size(), v);
      if (error != std::errc() || end != cell.data() + cell.size() || !std::isfinite(v))
        throw FormatError(file, "line " + std::to_string(line_no) + ", column " + std::to_string(column),
                          "not a finite number: '" + cell + "'");
      m[value++] = v;
    }
    if (value != 16) throw FormatError(file, "line " + std::to_string(line_no), "expected 16 numbers, found " + std::to_string(value));
    try {
      poses.push_back(geometry::Rigid3::fromRowMajor(m, 1e-4));
    } catch (const InvalidInput& e) {
      throw FormatError(file, "line " + std::to_string(line_no), e.what());
    }
  }
  return poses;
}

int runPivot(const std::string& file, bool as_json) {
  const std::vector<geometry::Rigid3> poses = readPoseCsv(file);
  const geometry::PivotCalibrationResult r = geometry::calibratePivot(poses);
  auto vec = [](const Eigen::Vector3d& v) { return nlohmann::json{v.x(), v.y(), v.z()}; };
  if (as_json) {
    std::cout << nlohmann::json{{"file", file},
                                {"poses", r.poses},
                                {"tip_in_marker_mm", vec(r.tip_in_marker_mm)},
                                {"pivot_in_tracker_mm", vec(r.pivot_in_tracker_mm)},
                                {"rms_mm", r.rms_mm},
                                {"max_residual_mm", r.max_residual_mm},
                                {"rotation_spread_deg", r.rotation_spread_deg}}
                     .dump(2)
              << '\n';
    return kExitOk;
  }
  std::cout << std::fixed << std::setprecision(3) << "Pivot calibration of " << file << " (" << r.poses
            << " poses, rotation spread " << std::setprecision(1) << r.rotation_spread_deg << " deg)\n"
            << std::setprecision(3) << "  tip in the marker frame     [" << r.tip_in_marker_mm.x() << ", "
            << r.tip_in_marker_mm.y() << ", " << r.tip_in_marker_mm.z() << "] mm (length " << r.tip_in_marker_mm.norm()
            << " mm)\n"
            << "  pivot in the tracker frame  [" << r.pivot_in_tracker_mm.x() << ", " << r.pivot_in_tracker_mm.y() << ", "
            << r.pivot_in_tracker_mm.z() << "] mm\n"
            << "  RMS residual                " << r.rms_mm << " mm (max " << r.max_residual_mm << " mm)\n";
  return kExitOk;
}

// "A:B" in seconds.
std::pair<double, double> parseWindow(const std::string& text, const std::string& option) {
  const auto colon = text.find(':');
  double a = 0, b = 0;
  const char* end = text.data() + text.size();
  if (colon == std::string::npos ||
      std::from_chars(text.data(), text.data() + colon, a).ptr != text.data() + colon ||
      std::from_chars(text.data() + colon + 1, end, b).ptr != end || !(a >= 0) || !(b > a))
    throw InvalidInput(option + ": expected FROM:TO in seconds with FROM < TO, got '" + text + "'");
  return {a, b};
}

}  // namespace

int runDrillCalibration(const DrillCalibrationOptions& o) {
  const auto pivot_window = parseWindow(o.pivot_window, "--pivot-s");
  const auto spin_window = parseWindow(o.spin_window, "--spin-s");
  session::RecordingReader reader = session::RecordingReader::open(o.recording);
  navigation::AnchoredTrackingOptions options;
  options.tag_decimate = o.decimate;
  std::string marker_name;
  if (o.drill == "cube") {
    options.image_markers.push_back(model::loadMarker(resourceDir() / "tools/drill_cube.json"));
    marker_name = options.image_markers.back().name;
  } else {
    options.ir_targets.push_back(model::loadIrTarget(o.drill));
    options.ir_sensor = o.sensor == "stereo" ? navigation::IrSensor::stereo : navigation::IrSensor::tof;
    marker_name = options.ir_targets.back().name;
  }
  navigation::AnchoredTracking tracking(navigation::rigCalibrationFromMetadata(reader.metadataJson(), o.recording), options);
  std::vector<geometry::Rigid3> pivot_poses, spin_poses;
  int seen = 0, tracked = 0;
  auto take = [&](const navigation::AnchoredTracking::Processed& processed) {
    const sensors::FrameHeader& header = processed.header;
    const double t = static_cast<double>(header.device_time_ns) * 1e-9;
    const bool in_pivot = t >= pivot_window.first && t <= pivot_window.second;
    const bool in_spin = t >= spin_window.first && t <= spin_window.second;
    if (!in_pivot && !in_spin) return;
    ++seen;
    const auto status = tracking.statuses().find(marker_name);
    if (status == tracking.statuses().end() || status->second.status != "ok" ||
        status->second.stamp != navigation::hostTime(header))
      return;
    ++tracked;
    const geometry::Rigid3 anchor_from_marker = tracking.graph().resolve("anchor", marker_name).dst_from_src;
    pivot_poses.push_back(anchor_from_marker);  // the tip rests in the divot in both windows
    if (in_spin) spin_poses.push_back(anchor_from_marker);
  };
  while (auto record = reader.next())
    for (const auto& processed : tracking.process(record->stream, record->frame)) take(processed);
  if (seen == 0) throw InvalidInput(o.recording + ": no frames of the drill's sensor in the pivot and spin windows");
  geometry::PivotCalibrationOptions pivot_options;
  pivot_options.outlier_factor = 3;  // a wrong marker pose now and then must not pull the tip
  const geometry::PivotCalibrationResult pivot = geometry::calibratePivot(pivot_poses, pivot_options);
  const geometry::AxisCalibrationResult axis = geometry::calibrateAxis(spin_poses, pivot.tip_in_marker_mm);
  navigation::DrillCalibration c;
  c.marker = marker_name;
  c.marker_from_drill = axis.marker_from_tool;
  c.pivot_rms_mm = pivot.rms_mm;
  c.axis_off_rms_deg = axis.off_axis_rms_deg;
  c.spin_deg = axis.spin_deg;
  c.pivot_poses = pivot.poses;
  c.spin_poses = static_cast<int>(spin_poses.size());
  c.recording = o.recording;
  navigation::saveDrillCalibration(c, o.out);
  const Eigen::Vector3d& tip = pivot.tip_in_marker_mm;
  if (o.json) {
    std::cout << nlohmann::json{{"out", o.out}, {"marker", marker_name}, {"frames", seen}, {"tracked", tracked},
                                {"tip_in_marker_mm", {tip.x(), tip.y(), tip.z()}},
                                {"axis_in_marker", {axis.axis_in_marker.x(), axis.axis_in_marker.y(), axis.axis_in_marker.z()}},
                                {"pivot_rms_mm", pivot.rms_mm}, {"pivot_outliers", pivot.rejected}, {"rotation_spread_deg", pivot.rotation_spread_deg},
                                {"spin_deg", axis.spin_deg}, {"axis_off_rms_deg", axis.off_axis_rms_deg}}
                     .dump(2)
              << '\n';
    return kExitOk;
  }
  std::cout << std::fixed << std::setprecision(3) << "Drill calibration of '" << marker_name << "' from " << o.recording
            << " (" << tracked << " of " << seen << " frames tracked)\n"
            << "  tip in the marker frame   [" << tip.x() << ", " << tip.y() << ", " << tip.z() << "] mm\n"
            << "  axis in the marker frame  [" << axis.axis_in_marker.x() << ", " << axis.axis_in_marker.y() << ", "
            << axis.axis_in_marker.z() << "]\n"
            << "  pivot: " << pivot.poses << " poses, rotation spread " << std::setprecision(1) << pivot.rotation_spread_deg
            << " deg, RMS " << std::setprecision(3) << pivot.rms_mm << " mm (" << pivot.rejected << " outliers dropped)\n"
            << "  spin: " << spin_poses.size() << " poses, " << std::setprecision(1) << axis.spin_deg << " deg, off-axis RMS "
            << std::setprecision(3) << axis.off_axis_rms_deg << " deg\n"
            << "  written to " << o.out << '\n';
  return kExitOk;
}

void addCalibrateCommands(CLI::App& app, Action& action) {
  CLI::App* calibrate = app.add_subcommand("calibrate", "Tool calibrations");
  calibrate->require_subcommand(1);
  static std::string file;
  static bool as_json = false;
  CLI::App* pivot = calibrate->add_subcommand("pivot", "Tip offset of a tracked tool pivoted about its tip");
  pivot->add_option("FILE", file, "CSV of tracker_from_marker poses: 16 columns m00..m33 (mm), optionally after a timestamp")
      ->required();
  pivot->add_flag("--json", as_json, "Print JSON");
  pivot->callback([&action] { action = [] { return runPivot(file, as_json); }; });

  static DrillCalibrationOptions drill;
  CLI::App* d = calibrate->add_subcommand("drill", "The drill's tip and axis from a recording of it pivoting and spinning in a divot");
  d->add_option("DIR", drill.recording, "Recording folder (or its session.hnrec), with the rig calibration in its metadata")->required();
  d->add_option("--drill", drill.drill, "The drill's marker: cube (default, the AprilTag cube in the pv frames) or an IR target definition file");
  d->add_option("--sensor", drill.sensor, "For an IR target: tof (default) or stereo")->check(CLI::IsMember({"tof", "stereo"}));
  d->add_option("--pivot-s", drill.pivot_window, "FROM:TO seconds in which the tip pivots in the divot")->required();
  d->add_option("--spin-s", drill.spin_window, "FROM:TO seconds in which the drill spins about its bit in the divot")->required();
  d->add_option("--out", drill.out, "Drill calibration file to write (JSON, version 1)")->required();
  d->add_option("--decimate", drill.decimate, "AprilTag quad decimation (default 1: full resolution)")->check(CLI::Range(1.0, 8.0));
  d->add_flag("--json", drill.json, "Print JSON");
  d->callback([&action] { action = [] { return runDrillCalibration(drill); }; });
}

}  // namespace hipnav::cli
