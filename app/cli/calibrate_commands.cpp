// hipnav-cli calibrate pivot: a tracked tool's tip from a recording of it pivoting in a divot.
#include <charconv>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "base/error.h"
#include "commands.h"
#include "geometry/pivot_calibration.h"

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

}  // namespace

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
}

}  // namespace hipnav::cli
