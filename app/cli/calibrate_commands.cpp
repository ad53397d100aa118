// hipnav-cli calibrate pivot (a tracked tool's tip from poses of it pivoting in a divot), calibrate drill (the
// drill's tip and axis in its marker's frame, from a recording of it pivoting and spinning in a divot) and
// calibrate hand-eye (the robot-held camera on the flange, ee_from_cam, from flange and marker pose pairs; or
// simulated pairs written with --simulate).
#include <charconv>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "base/error.h"
#include "commands.h"
#include "geometry/axis_calibration.h"
#include "geometry/pivot_calibration.h"
#include "geometry/pose_json.h"
#include "model/ir_target.h"
#include "navigation/anchored_tracking.h"
#include "navigation/depth_colour_calibration.h"
#include "navigation/drill_calibrator.h"
#include "navigation/hand_eye_views.h"
#include "navigation/pv_calibration.h"
#include "robot/hand_eye.h"
#include "robot/hand_eye_io.h"
#include "session/recording.h"
#include "sim/scenario.h"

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

struct HandEyeCliOptions {
  std::string file;          // the pairs file (hipnav-hand-eye-pairs, version 1)
  std::string out;           // calibration file to write; with --simulate, the pairs file to write
  std::string method = "best";
  bool no_refine = false;
  int simulate = 0;          // > 0: write this many simulated pairs instead of calibrating
  std::string scenario;      // with --simulate: the camera mounted as in this scenario's robot (its ee_from_cam)
  std::uint64_t seed = 1;
  double noise_mm = 0.5, noise_deg = 0.2;                 // on the camera's marker poses
  double flange_noise_mm = 0.1, flange_noise_deg = 0.02;  // on the flange poses
  bool views = false;        // FILE is a recording of the arm's still views of a tag board
  std::string marker;        // with --views: the board (default resources/tools/marker1.json)
  std::string rig_calibration;  // with --views: the lab's cam_from_cam_rgb (calibrate depth-colour) over the recording's
  bool json = false;
};

// A recording's published rig calibration, with the lab's file (hipnav-rig-calibration) over it when given.
navigation::RigCalibration recordingRig(const session::RecordingReader& reader, const std::string& recording, const std::string& rig_file) {
  navigation::RigCalibration rig = navigation::rigCalibrationFromMetadata(reader.metadataJson(), recording);
  if (!rig_file.empty()) navigation::applyRigCalibrationUpdate(rig, navigation::loadRigCalibrationUpdate(rig_file));
  return rig;
}

nlohmann::json vecJson(const Eigen::Vector3d& v) { return nlohmann::json{v.x(), v.y(), v.z()}; }

int runHandEyeSimulation(const HandEyeCliOptions& o) {
  if (!o.file.empty()) throw InvalidInput("calibrate hand-eye: give either FILE or --simulate N, not both");
  if (o.out.empty()) throw InvalidInput("calibrate hand-eye --simulate: --out (the pairs file to write) is required");
  robot::HandEyeSimulationOptions sim_options;
  sim_options.pairs = o.simulate;
  sim_options.seed = o.seed;
  sim_options.marker_noise_mm = o.noise_mm;
  sim_options.marker_noise_rad = o.noise_deg * M_PI / 180;
  sim_options.flange_noise_mm = o.flange_noise_mm;
  sim_options.flange_noise_rad = o.flange_noise_deg * M_PI / 180;
  if (!o.scenario.empty()) sim_options.ee_from_cam = sim::loadScenario(o.scenario, resourceDir()).scenario.robot.ee_from_cam;
  const robot::HandEyeSimulation sim = robot::simulateHandEyePairs(robot::ArmModel::iiwa14R820(), sim_options);
  robot::HandEyePairsFile data;
  data.pairs = sim.pairs;
  data.truth_ee_from_cam = sim.ee_from_cam;
  data.truth_base_from_marker = sim.base_from_marker;
  robot::saveHandEyePairs(data, o.out);
  if (o.json) {
    std::cout << nlohmann::json{{"out", o.out}, {"pairs", sim.pairs.size()}, {"seed", o.seed}}.dump(2) << '\n';
    return kExitOk;
  }
  std::cout << "Simulated " << sim.pairs.size() << " hand-eye pairs (LBR iiwa 14 R820, seed " << o.seed << ", camera noise "
            << o.noise_mm << " mm / " << o.noise_deg << " deg, flange noise " << o.flange_noise_mm << " mm / "
            << o.flange_noise_deg << " deg) written to " << o.out << '\n';
  return kExitOk;
}

robot::HandEyeOptions handEyeOptions(const HandEyeCliOptions& o) {
  robot::HandEyeOptions options;
  options.method = robot::handEyeMethodFromName(o.method);
  options.refine = !o.no_refine;
  return options;
}

// The calibration as text or JSON; `extra` (JSON) adds the procedure's own figures.
int printHandEye(const HandEyeCliOptions& o, const robot::HandEyeResult& r, const std::optional<geometry::Rigid3>& truth,
                 const nlohmann::json& extra = nlohmann::json::object(), const std::string& extra_text = "") {
  constexpr double kDeg = 180 / M_PI;
  const Eigen::Vector3d t = r.ee_from_cam.translation();
  const Eigen::Vector3d w = r.ee_from_cam.rotationVector() * kDeg;
  std::optional<double> error_mm, error_deg;
  if (truth) {
    error_mm = geometry::translationDistance(r.ee_from_cam, *truth);
    error_deg = geometry::rotationDistance(r.ee_from_cam, *truth) * kDeg;
  }
  if (o.json) {
    nlohmann::json methods = nlohmann::json::array();
    for (const robot::HandEyeMethodSummary& m : r.methods)
      methods.push_back({{"method", robot::handEyeMethodName(m.method)}, {"ok", m.ok}, {"rms_mm", m.rms_mm}, {"rms_deg", m.rms_rad * kDeg}});
    nlohmann::json out = {{"file", o.file},
                          {"pairs", r.pairs},
                          {"method", robot::handEyeMethodName(r.method)},
                          {"refined", r.refined},
                          {"ee_from_cam", geometry::rowMajorJson(r.ee_from_cam)},
                          {"translation_mm", vecJson(t)},
                          {"rotation_vector_deg", vecJson(w)},
                          {"rms_mm", r.rms_mm},
                          {"max_mm", r.max_mm},
                          {"rms_deg", r.rms_rad * kDeg},
                          {"max_deg", r.max_rad * kDeg},
                          {"rotation_spread_deg", r.rotation_spread_rad * kDeg},
                          {"axis_spread_deg", r.axis_spread_rad * kDeg},
                          {"residual_mm", r.residual_mm},
                          {"methods", methods}};
    if (error_mm) {
      out["truth_error_mm"] = *error_mm;
      out["truth_error_deg"] = *error_deg;
    }
    if (!o.out.empty()) out["out"] = o.out;
    out.update(extra);
    std::cout << out.dump(2) << '\n';
    return kExitOk;
  }
  std::cout << std::fixed << std::setprecision(3) << "Hand-eye calibration of " << o.file << " (" << r.pairs
            << " pairs, rotation spread " << std::setprecision(1) << r.rotation_spread_rad * kDeg << " deg, axis spread "
            << r.axis_spread_rad * kDeg << " deg)\n"
            << "  method                  " << robot::handEyeMethodName(r.method) << (r.refined ? " + refinement" : "") << '\n'
            << std::setprecision(3) << "  ee_from_cam translation [" << t.x() << ", " << t.y() << ", " << t.z() << "] mm\n"
            << "  ee_from_cam rotation    [" << w.x() << ", " << w.y() << ", " << w.z() << "] deg (rotation vector)\n"
            << "  residual                " << r.rms_mm << " mm RMS (max " << r.max_mm << " mm), " << r.rms_rad * kDeg
            << " deg RMS (max " << r.max_rad * kDeg << " deg)\n";
  if (error_mm)
    std::cout << "  against the file's truth " << *error_mm << " mm, " << *error_deg << " deg\n";
  std::cout << extra_text;
  if (!o.out.empty()) std::cout << "  written to " << o.out << '\n';
  return kExitOk;
}


int runHandEyeFromPairs(const HandEyeCliOptions& o) {
  const robot::HandEyePairsFile data = robot::loadHandEyePairs(o.file);
  robot::HandEyeResult r;
  try {
    r = robot::calibrateHandEye(data.pairs, handEyeOptions(o));
  } catch (const InvalidInput& e) {
    throw InvalidInput(o.file + ": " + e.what());
  }
  if (!o.out.empty()) robot::saveHandEyeCalibration(r, o.file, o.out);
  return printHandEye(o, r, data.truth_ee_from_cam);
}

// dst_from_src = world_from_dst^-1 * world_from_src from a simulator recording's truth.jsonl (its first line), for
// the error reports; nothing for a recording without one.
std::optional<geometry::Rigid3> firstTruth(const std::filesystem::path& recording, const char* world_from_dst, const char* world_from_src) {
  std::ifstream in(recording / "truth.jsonl");
  std::string line;
  if (!in || !std::getline(in, line)) return std::nullopt;
  const nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
  if (!j.is_object() || !j.contains(world_from_dst) || !j.contains(world_from_src)) return std::nullopt;
  const std::string name = (recording / "truth.jsonl").string();
  return geometry::readRowMajorPose(j[world_from_dst], name, world_from_dst).inverse() *
         geometry::readRowMajorPose(j[world_from_src], name, world_from_src);
}

// From a recording of the arm holding the camera still at views of the board (robot and color streams).
int runHandEyeFromViews(const HandEyeCliOptions& o) {
  session::RecordingReader reader = session::RecordingReader::open(o.file);
  const navigation::RigCalibration rig = recordingRig(reader, o.file, o.rig_calibration);
  navigation::requireRigFields(rig, {"cam_from_cam_rgb"}, "calibrate hand-eye --views");
  const model::MarkerDefinition board = model::loadMarker(o.marker.empty() ? resourceDir() / "tools/marker1.json" : std::filesystem::path(o.marker));
  navigation::HandEyeViewCollector collector(board);
  bool robot_seen = false;
  while (auto record = reader.next()) {
    if (const auto* robot = std::get_if<sensors::RobotState>(record->frame.get())) {
      collector.addRobot(*robot);
      robot_seen = true;
    } else if (const auto* color = std::get_if<sensors::ColorFrame>(record->frame.get()); color && record->stream == "color") {
      collector.addColor(*color);
    }
  }
  if (!robot_seen) throw InvalidInput(o.file + ": no robot stream (the flange poses of the views)");
  navigation::HandEyeViewResult r;
  try {
    r = collector.calibrate(rig.cam_from_cam_rgb, rig.sigmaOf("cam_from_cam_rgb").value_or(geometry::CalibrationSigma{}), handEyeOptions(o));
  } catch (const InvalidInput& e) {
    throw InvalidInput(o.file + ": " + e.what());
  }
  if (!o.out.empty()) robot::saveHandEyeCalibration(r.calibration, o.file, o.out, r.predicted, r.colour_chain);
  const nlohmann::json extra = {{"views", r.views.size()}, {"color_frames", r.color_frames}, {"boards_seen", r.boards_seen},
                                {"cam_from_cam_rgb", geometry::rowMajorJson(rig.cam_from_cam_rgb)},
                                {"view_frames", r.still_frames}, {"predicted_mm", r.predicted.mm}, {"predicted_deg", r.predicted.deg}};
  std::ostringstream text;
  text << std::fixed << std::setprecision(2) << "  views                   " << r.views.size() << " still views of '" << board.name
       << "' (" << r.still_frames << " of " << r.boards_seen << " frames that saw it, " << r.color_frames << " colour frames)\n"
       << "  predicted error         " << r.predicted.mm << " mm, " << r.predicted.deg << " deg (1 sigma, with the rig's cam_from_cam_rgb)\n";
  return printHandEye(o, r.calibration, firstTruth(o.file, "world_from_ee", "world_from_cam"), extra, text.str());
}

struct Marker2CliOptions {
  std::string recording;
  std::string hand_eye;  // hipnav-hand-eye-calibration of this camera mount
  std::string marker;    // default resources/tools/marker2.json
  std::string out;       // hipnav-rig-calibration, merged into when it exists
  std::string rig_calibration;  // the lab's cam_from_cam_rgb over the recording's (the one the hand-eye used)
  bool json = false;
};

// marker2 on the robot's base, located by the robot-held camera's still views of it.
int runMarker2Calibration(const Marker2CliOptions& o) {
  session::RecordingReader reader = session::RecordingReader::open(o.recording);
  const navigation::RigCalibration rig = recordingRig(reader, o.recording, o.rig_calibration);
  navigation::requireRigFields(rig, {"cam_from_cam_rgb"}, "calibrate marker2");
  const model::MarkerDefinition board = model::loadMarker(o.marker.empty() ? resourceDir() / "tools/marker2.json" : std::filesystem::path(o.marker));
  const geometry::Rigid3 ee_from_cam = robot::loadHandEyeCalibration(o.hand_eye);
  // The colour camera's mount as the views calibrated it; for a hand-eye from elsewhere, its error and the factory
  // cam_from_cam_rgb's (0.5 mm / 0.2 deg where the file states none: an estimate).
  const geometry::CalibrationSigma cam_rgb_sigma = rig.sigmaOf("cam_from_cam_rgb").value_or(geometry::CalibrationSigma{});
  const geometry::CalibrationSigma hand_eye_sigma = robot::loadHandEyePredictedError(o.hand_eye).value_or(geometry::CalibrationSigma{0.5, 0.2});
  const geometry::CalibrationSigma chain = robot::loadHandEyePredictedError(o.hand_eye, "colour_chain_error")
                                               .value_or(geometry::CalibrationSigma{std::hypot(hand_eye_sigma.mm, cam_rgb_sigma.mm),
                                                                                    std::hypot(hand_eye_sigma.deg, cam_rgb_sigma.deg)});
  navigation::HandEyeViewCollector collector(board);
  while (auto record = reader.next()) {
    if (const auto* robot = std::get_if<sensors::RobotState>(record->frame.get())) collector.addRobot(*robot);
    else if (const auto* color = std::get_if<sensors::ColorFrame>(record->frame.get()); color && record->stream == "color") collector.addColor(*color);
  }
  navigation::BoardOnTheBase b;
  try {
    b = navigation::locateBoardOnTheBase(collector.views(), ee_from_cam, rig.cam_from_cam_rgb, chain);
  } catch (const InvalidInput& e) {
    throw InvalidInput(o.recording + ": " + board.name + " (" + std::to_string(collector.boardsSeen()) + " of " +
                       std::to_string(collector.colorFrames()) + " colour frames saw it): " + e.what());
  }
  navigation::RigCalibrationUpdate update;
  if (std::filesystem::exists(o.out)) update = navigation::loadRigCalibrationUpdate(o.out);
  update.poses["base_from_marker2"] = b.base_from_marker;
  update.sigma["base_from_marker2"] = b.predicted;
  update.source["base_from_marker2"] = "calibrate marker2 " + o.recording + " --hand-eye " + o.hand_eye +
                                       (o.rig_calibration.empty() ? "" : " --rig-calibration " + o.rig_calibration);
  navigation::saveRigCalibrationUpdate(update, o.out);
  constexpr double kDeg = 180 / M_PI;
  std::optional<double> error_mm, error_deg;
  if (const auto truth = firstTruth(o.recording, "world_from_base", "world_from_marker2")) {
    error_mm = geometry::translationDistance(b.base_from_marker, *truth);
    error_deg = geometry::rotationDistance(b.base_from_marker, *truth) * kDeg;
  }
  if (o.json) {
    nlohmann::json j = {{"out", o.out}, {"views", b.views}, {"base_from_marker2", geometry::rowMajorJson(b.base_from_marker)},
                        {"spread_mm", b.spread_mm}, {"spread_deg", b.spread_deg}, {"distance_mm", b.distance_mm},
                        {"predicted_mm", b.predicted.mm}, {"predicted_deg", b.predicted.deg}};
    if (error_mm) j.update({{"truth_error_mm", *error_mm}, {"truth_error_deg", *error_deg}});
    std::cout << j.dump(2) << '\n';
    return kExitOk;
  }
  const Eigen::Vector3d t = b.base_from_marker.translation();
  std::cout << std::fixed << std::setprecision(2) << "marker2 on the robot's base from " << o.recording << " (" << b.views
            << " still views, " << b.distance_mm << " mm away on average)\n"
            << "  base_from_marker2 translation [" << t.x() << ", " << t.y() << ", " << t.z() << "] mm\n"
            << "  views' spread           " << b.spread_mm << " mm, " << b.spread_deg << " deg RMS\n"
            << "  predicted error         " << b.predicted.mm << " mm, " << b.predicted.deg << " deg (1 sigma, the colour camera's mount included)\n";
  if (error_mm) std::cout << "  against the simulator's truth " << *error_mm << " mm, " << *error_deg << " deg\n";
  std::cout << "  written to " << o.out << '\n';
  return kExitOk;
}

struct DepthColourCliOptions {
  std::string recording;
  std::string marker;  // default resources/tools/marker1.json
  std::string out;     // hipnav-rig-calibration, merged into when it exists
  bool json = false;
};

// The depth camera's colour camera against its depth sensor, from the arm's still views of a tag board.
int runDepthColourCalibration(const DepthColourCliOptions& o) {
  session::RecordingReader reader = session::RecordingReader::open(o.recording);
  const navigation::RigCalibration rig = navigation::rigCalibrationFromMetadata(reader.metadataJson(), o.recording);
  navigation::requireRigFields(rig, {"cam_from_cam_rgb"}, "calibrate depth-colour");
  const model::MarkerDefinition board = model::loadMarker(o.marker.empty() ? resourceDir() / "tools/marker1.json" : std::filesystem::path(o.marker));
  navigation::HandEyeViewCollector collector(board);
  std::vector<sensors::DepthFrame> depth;
  while (auto record = reader.next()) {
    if (const auto* robot = std::get_if<sensors::RobotState>(record->frame.get())) collector.addRobot(*robot);
    else if (const auto* color = std::get_if<sensors::ColorFrame>(record->frame.get()); color && record->stream == "color") collector.addColor(*color);
    else if (const auto* d = std::get_if<sensors::DepthFrame>(record->frame.get())) depth.push_back(*d);
  }
  navigation::DepthColourResult r;
  try {
    r = navigation::calibrateDepthToColour(collector.views(), depth, board, rig.cam_from_cam_rgb);
  } catch (const InvalidInput& e) {
    throw InvalidInput(o.recording + ": " + board.name + " (" + std::to_string(collector.boardsSeen()) + " of " +
                       std::to_string(collector.colorFrames()) + " colour frames saw it, " + std::to_string(depth.size()) +
                       " depth frames): " + e.what());
  }
  navigation::RigCalibrationUpdate update;
  if (std::filesystem::exists(o.out)) update = navigation::loadRigCalibrationUpdate(o.out);
  update.poses["cam_from_cam_rgb"] = r.cam_from_cam_rgb;
  update.sigma["cam_from_cam_rgb"] = r.predicted;
  update.source["cam_from_cam_rgb"] = "calibrate depth-colour " + o.recording;
  navigation::saveRigCalibrationUpdate(update, o.out);
  constexpr double kDeg = 180 / M_PI;
  std::optional<double> error_mm, error_deg, factory_mm, factory_deg;
  if (const auto truth = firstTruth(o.recording, "world_from_cam", "world_from_cam_rgb")) {
    error_mm = geometry::translationDistance(r.cam_from_cam_rgb, *truth);
    error_deg = geometry::rotationDistance(r.cam_from_cam_rgb, *truth) * kDeg;
    factory_mm = geometry::translationDistance(rig.cam_from_cam_rgb, *truth);
    factory_deg = geometry::rotationDistance(rig.cam_from_cam_rgb, *truth) * kDeg;
  }
  if (o.json) {
    nlohmann::json j = {{"out", o.out}, {"views", r.views.size()}, {"cam_from_cam_rgb", geometry::rowMajorJson(r.cam_from_cam_rgb)},
                        {"normal_spread_deg", r.normal_spread_deg}, {"normal_rms_deg", r.normal_rms_deg},
                        {"offset_rms_mm", r.offset_rms_mm}, {"predicted_mm", r.predicted.mm}, {"predicted_deg", r.predicted.deg}};
    if (error_mm) j.update({{"truth_error_mm", *error_mm}, {"truth_error_deg", *error_deg}, {"factory_error_mm", *factory_mm}, {"factory_error_deg", *factory_deg}});
    std::cout << j.dump(2) << '\n';
    return kExitOk;
  }
  const Eigen::Vector3d t = r.cam_from_cam_rgb.translation();
  std::cout << std::fixed << std::setprecision(3) << "The depth camera's colour camera from " << o.recording << " (" << r.views.size()
            << " still views of '" << board.name << "', normals spread " << std::setprecision(1) << r.normal_spread_deg
            << " deg RMS where least)\n"
            << std::setprecision(3) << "  cam_from_cam_rgb translation [" << t.x() << ", " << t.y() << ", " << t.z() << "] mm\n"
            << "  residual                " << r.normal_rms_deg << " deg (normals), " << r.offset_rms_mm << " mm (planes) RMS\n"
            << "  predicted error         " << r.predicted.mm << " mm, " << r.predicted.deg << " deg (1 sigma)\n";
  if (error_mm)
    std::cout << "  against the simulator's truth " << *error_mm << " mm, " << *error_deg << " deg (factory: " << *factory_mm << " mm, "
              << *factory_deg << " deg)\n";
  std::cout << "  written to " << o.out << '\n';
  return kExitOk;
}

struct PvCliOptions {
  std::string recording;
  std::string marker;  // the tool's tag marker: a definition file (default resources/tools/pv_calibration_plate.json)
  std::string target;  // the tool's IR target (default resources/tools/ir_target_pv_plate.json)
  std::string out;              // hipnav-rig-calibration, merged into when it exists
  double decimate = 1;
  std::string sensor = "tof";  // the IR sensor the target is tracked in: tof or stereo
  bool json = false;
};

int printPvCalibration(const PvCliOptions& o, const navigation::PvCalibrationResult& r, const std::string& tool,
                       const geometry::Rigid3& factory_ir_from_pv, const std::optional<geometry::Rigid3>& truth) {
  constexpr double kDeg = 180 / M_PI;
  std::optional<double> factory_mm, factory_deg, error_mm, error_deg, at_tool_mm;
  // A rotation error and the translation error it induces cancel where the tool was shown: what the pv and the ToF
  // disagree by there, on the pv's axis at the tool's mean distance.
  const Eigen::Vector3d& tool_in_pv = r.predicted.about_mm;
  if (truth) {
    at_tool_mm = (r.ir_from_pv * tool_in_pv - *truth * tool_in_pv).norm();
    factory_mm = geometry::translationDistance(factory_ir_from_pv, *truth);
    factory_deg = geometry::rotationDistance(factory_ir_from_pv, *truth) * kDeg;
    error_mm = geometry::translationDistance(r.ir_from_pv, *truth);
    error_deg = geometry::rotationDistance(r.ir_from_pv, *truth) * kDeg;
  }
  if (o.json) {
    nlohmann::json j = {{"out", o.out}, {"pairs", r.pairs.size()}, {"pv_frames", r.pv_frames}, {"markers_seen", r.markers_seen},
                        {"ir_frames", r.ir_frames}, {"relative_to", r.predicted.relative_to}, {"targets_seen", r.targets_seen},
                        {"holo_from_pv", geometry::rowMajorJson(r.holo_from_pv)}, {"ir_from_pv", geometry::rowMajorJson(r.ir_from_pv)},
                        {"rms_mm", r.fit.rms_mm}, {"rms_deg", r.fit.rms_rad * kDeg}, {"predicted_mm", r.predicted.mm},
                        {"predicted_deg", r.predicted.deg}, {"mean_distance_mm", r.mean_distance_mm}};
    if (error_mm)
      j.update({{"factory_error_mm", *factory_mm}, {"factory_error_deg", *factory_deg}, {"truth_error_mm", *error_mm},
                {"truth_error_deg", *error_deg}, {"truth_error_at_tool_mm", *at_tool_mm}});
    std::cout << j.dump(2) << '\n';
    return kExitOk;
  }
  std::cout << std::fixed << std::setprecision(2) << "pv camera against the " << o.sensor << " from " << o.recording << " ('" << tool << "' on one tool)\n"
            << "  pairs                   " << r.pairs.size() << " (the marker in " << r.markers_seen << " of " << r.pv_frames
            << " pv frames, the target in " << r.targets_seen << " of " << r.ir_frames << " " << o.sensor << " frames, at "
            << std::setprecision(0) << r.mean_distance_mm << std::setprecision(2) << " mm on average)\n"
            << "  residual                " << r.fit.rms_mm << " mm, " << r.fit.rms_rad * kDeg << " deg RMS (max " << r.fit.max_mm << " mm)\n"
            << "  predicted error         " << r.predicted.mm << " mm, " << r.predicted.deg << " deg (1 sigma, against the " << o.sensor << ")\n";
  if (error_mm)
    std::cout << "  against the simulator's truth " << *error_mm << " mm, " << *error_deg << " deg (the factory's: " << *factory_mm
              << " mm, " << *factory_deg << " deg); " << *at_tool_mm << " mm at the tool's distance\n";
  std::cout << "  written to " << o.out << " (holo_from_pv)\n";
  return kExitOk;
}

// The pv camera refined against the ToF or the stereo pair from a tool carrying tags and IR spheres (navigation/pv_calibration.h).
int runPvCalibration(const PvCliOptions& o) {
  session::RecordingReader reader = session::RecordingReader::open(o.recording);
  const navigation::RigCalibration rig = navigation::rigCalibrationFromMetadata(reader.metadataJson(), o.recording);
  navigation::requireRigFields(rig, {o.sensor == "tof" ? "holo_from_tof" : "holo_from_stereo_left", "holo_from_pv"}, "calibrate pv");
  const geometry::Rigid3& holo_from_ir = o.sensor == "tof" ? rig.holo_from_tof : rig.holo_from_stereo_left;
  const std::filesystem::path marker_file = o.marker.empty() ? resourceDir() / "tools/pv_calibration_plate.json" : std::filesystem::path(o.marker);
  const std::filesystem::path target_file = o.target.empty() ? resourceDir() / "tools/ir_target_pv_plate.json" : std::filesystem::path(o.target);
  const model::MarkerDefinition marker = model::loadMarker(marker_file);
  const model::IrTargetDefinition target = model::loadIrTarget(target_file);
  navigation::PvCalibrationOptions options;
  options.tag_decimate = o.decimate;
  options.sensor = o.sensor == "stereo" ? navigation::IrSensor::stereo : navigation::IrSensor::tof;
  navigation::PvCalibrationCollector collector(marker, target, options);
  bool ir_seen = false, pv_seen = false;
  while (auto record = reader.next()) {
    if (const auto* tof = std::get_if<sensors::TofFrame>(record->frame.get()); tof && o.sensor == "tof") {
      collector.addTof(*tof);
      ir_seen = true;
    } else if (const auto* stereo = std::get_if<sensors::StereoIrFrame>(record->frame.get()); stereo && o.sensor == "stereo") {
      collector.addStereo(*stereo);
      ir_seen = true;
    } else if (const auto* pv = std::get_if<sensors::ColorFrame>(record->frame.get()); pv && record->stream == "pv") {
      collector.addPv(*pv);
      pv_seen = true;
    }
  }
  if (!ir_seen) throw InvalidInput(o.recording + ": no " + o.sensor + " stream (the IR target's poses)");
  if (!pv_seen) throw InvalidInput(o.recording + ": no pv stream (the marker's poses)");
  navigation::PvCalibrationResult r;
  try {
    r = collector.calibrate(holo_from_ir);
  } catch (const InvalidInput& e) {
    throw InvalidInput(o.recording + ": " + e.what());
  }
  // Relative to the IR sensor (the navigation adds that sensor's own error where the pv is used against another).
  const geometry::CalibrationSigma& sigma = r.predicted;
  navigation::RigCalibrationUpdate update;
  if (std::filesystem::exists(o.out)) update = navigation::loadRigCalibrationUpdate(o.out);
  update.poses["holo_from_pv"] = r.holo_from_pv;
  update.sigma["holo_from_pv"] = sigma;
  // The command as given (a default tool is the shipped one, named as such: no machine's paths in a lab's file).
  update.source["holo_from_pv"] = "calibrate pv " + o.recording + " --sensor " + o.sensor + (o.marker.empty() ? "" : " --marker " + o.marker) +
                                  (o.target.empty() ? "" : " --ir-target " + o.target);
  navigation::saveRigCalibrationUpdate(update, o.out);
  // Against the truth, relative to the ToF (what the pair of sensors needs): the factory's and the refined.
  return printPvCalibration(o, r, marker.name + "' and '" + target.name, holo_from_ir.inverse() * rig.holo_from_pv,
                            firstTruth(o.recording, o.sensor == "tof" ? "world_from_tof" : "world_from_stereo_left", "world_from_pv"));
}

int runHandEye(const HandEyeCliOptions& o) {
  if (o.simulate > 0) return runHandEyeSimulation(o);
  if (!o.scenario.empty()) throw InvalidInput("calibrate hand-eye: --scenario is for --simulate N");
  if (o.file.empty()) throw InvalidInput("calibrate hand-eye: FILE (a hipnav-hand-eye-pairs file, or a recording with --views) or --simulate N is required");
  if (o.views) return runHandEyeFromViews(o);
  if (!o.marker.empty()) throw InvalidInput("calibrate hand-eye: --marker is for --views");
  return runHandEyeFromPairs(o);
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
  const navigation::RigCalibration rig = navigation::rigCalibrationFromMetadata(reader.metadataJson(), o.recording);
  navigation::requireRigFields(rig, {o.drill == "cube" ? "holo_from_pv" : o.sensor == "stereo" ? "holo_from_stereo_left" : "holo_from_tof"},
                               "calibrate drill");
  navigation::AnchoredTracking tracking(rig, options);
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
  const navigation::MarkerGeometry geometry = options.ir_targets.empty() ? navigation::markerGeometry(options.image_markers.back())
                                                                         : navigation::markerGeometry(options.ir_targets.back());
  navigation::DrillCalibrationFit fit;
  try {
    fit = navigation::fitDrillCalibration(marker_name, geometry, pivot_poses, spin_poses);
  } catch (const InvalidInput& e) {
    throw InvalidInput(o.recording + ": " + e.what());
  }
  fit.calibration.recording = o.recording;
  navigation::saveDrillCalibration(fit.calibration, o.out);
  const geometry::PivotCalibrationResult& pivot = fit.pivot;
  const geometry::AxisCalibrationResult& axis = fit.axis;
  const Eigen::Vector3d& tip = pivot.tip_in_marker_mm;
  if (o.json) {
    std::cout << nlohmann::json{{"out", o.out}, {"marker", marker_name}, {"frames", seen}, {"tracked", tracked},
                                {"tip_in_marker_mm", {tip.x(), tip.y(), tip.z()}},
                                {"axis_in_marker", {axis.axis_in_marker.x(), axis.axis_in_marker.y(), axis.axis_in_marker.z()}},
                                {"pivot_rms_mm", pivot.rms_mm}, {"pivot_outliers", pivot.rejected}, {"rotation_spread_deg", pivot.rotation_spread_deg},
                                {"spin_deg", axis.spin_deg}, {"axis_off_rms_deg", axis.off_axis_rms_deg},
                                {"predicted_tip_mm", fit.calibration.tipSigmaMm()}, {"predicted_axis_deg", fit.calibration.axisSigmaDeg()}}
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
            << "  predicted error (1 sigma) " << std::setprecision(2) << fit.calibration.tipSigmaMm() << " mm at the tip, "
            << fit.calibration.axisSigmaDeg() << " deg on the axis\n"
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

  static Marker2CliOptions marker2;
  CLI::App* m2 = calibrate->add_subcommand("marker2", "marker2 on the robot's base (base_from_marker2) from the robot-held camera's views of it");
  m2->add_option("REC_DIR", marker2.recording, "Recording (robot and color streams) of the arm holding the camera still at views of marker2")->required();
  m2->add_option("--hand-eye", marker2.hand_eye, "Hand-eye calibration of this camera mount (calibrate hand-eye --views)")->required();
  m2->add_option("--marker", marker2.marker, "marker2's definition (default resources/tools/marker2.json)");
  m2->add_option("--out", marker2.out, "Rig calibration file to write (hipnav-rig-calibration; merged into when it exists)")->required();
  m2->add_option("--rig-calibration", marker2.rig_calibration, "The lab's rig calibration over the recording's (its cam_from_cam_rgb: the one the hand-eye calibration used)");
  m2->add_flag("--json", marker2.json, "Print JSON");
  m2->callback([&action] { action = [] { return runMarker2Calibration(marker2); }; });
  static DepthColourCliOptions depth_colour;
  CLI::App* dc = calibrate->add_subcommand("depth-colour", "The depth camera's colour camera against its depth sensor (cam_from_cam_rgb) from still views of a tag board");
  dc->add_option("REC_DIR", depth_colour.recording, "Recording (robot, color and depth streams) of the arm holding the camera still at tilted views of the board")->required();
  dc->add_option("--marker", depth_colour.marker, "The board's marker definition, with its body (default resources/tools/marker1.json)");
  dc->add_option("--out", depth_colour.out, "Rig calibration file to write (hipnav-rig-calibration; merged into when it exists)")->required();
  dc->add_flag("--json", depth_colour.json, "Print JSON");
  dc->callback([&action] { action = [] { return runDepthColourCalibration(depth_colour); }; });
  static PvCliOptions pv;
  CLI::App* pvc = calibrate->add_subcommand("pv", "The headset's pv camera against its ToF or stereo pair (holo_from_pv) from a tool with tags and IR spheres");
  pvc->add_option("REC_DIR", pv.recording, "Recording (tof and pv streams) of the tool turned slowly in view of both")->required();
  pvc->add_option("--marker", pv.marker, "The tool's tag marker definition (default: the pv calibration tool's plate, resources/tools/pv_calibration_plate.json)");
  pvc->add_option("--ir-target", pv.target, "The tool's IR target definition (default: its spheres, resources/tools/ir_target_pv_plate.json)");
  pvc->add_option("--out", pv.out, "Rig calibration file to write (hipnav-rig-calibration; merged into when it exists)")->required();
  pvc->add_option("--decimate", pv.decimate, "AprilTag quad decimation (default 1: full resolution)")->check(CLI::Range(1.0, 8.0));
  pvc->add_option("--sensor", pv.sensor, "The IR sensor that tracks the spheres: tof (default) or stereo")->check(CLI::IsMember({"tof", "stereo"}));
  pvc->add_flag("--json", pv.json, "Print JSON");
  pvc->callback([&action] { action = [] { return runPvCalibration(pv); }; });
  static HandEyeCliOptions hand_eye;
  CLI::App* he = calibrate->add_subcommand(
      "hand-eye", "The robot-held camera on the flange (ee_from_cam) from flange and marker pose pairs (docs/robot.md)");
  he->add_option("FILE", hand_eye.file, "Pairs file (JSON, format hipnav-hand-eye-pairs, version 1), or with --views a recording");
  he->add_option("--out", hand_eye.out,
                 "Calibration file to write (JSON, hipnav-hand-eye-calibration version 1); with --simulate the pairs file");
  he->add_option("--method", hand_eye.method, "best (default: the smallest residual), tsai, park, horaud, andreff, daniilidis")
      ->check(CLI::IsMember({"best", "tsai", "park", "horaud", "andreff", "daniilidis"}));
  he->add_flag("--no-refine", hand_eye.no_refine, "Keep the closed-form solution (no joint least-squares refinement)");
  he->add_option("--simulate", hand_eye.simulate, "Write N simulated pairs (simulated LBR iiwa 14 and marker) to --out instead")
      ->check(CLI::Range(1, 10000));
  he->add_option("--seed", hand_eye.seed, "Simulation seed (default 1)");
  he->add_option("--scenario", hand_eye.scenario,
                 "With --simulate: mount the camera as the scenario's robot does (its ee_from_cam), to calibrate that room");
  he->add_option("--noise-mm", hand_eye.noise_mm, "Simulated camera noise per axis, mm (default 0.5)")->check(CLI::NonNegativeNumber);
  he->add_option("--noise-deg", hand_eye.noise_deg, "Simulated camera noise per axis, deg (default 0.2)")->check(CLI::NonNegativeNumber);
  he->add_option("--flange-noise-mm", hand_eye.flange_noise_mm, "Simulated flange noise per axis, mm (default 0.1)")
      ->check(CLI::NonNegativeNumber);
  he->add_option("--flange-noise-deg", hand_eye.flange_noise_deg, "Simulated flange noise per axis, deg (default 0.02)")
      ->check(CLI::NonNegativeNumber);
  he->add_flag("--views", hand_eye.views,
               "FILE is a recording (robot and color streams) of the arm holding the camera still at views of a tag board");
  he->add_option("--marker", hand_eye.marker, "With --views: the board's marker definition (default resources/tools/marker1.json)");
  he->add_option("--rig-calibration", hand_eye.rig_calibration, "With --views: the lab's rig calibration over the recording's (its cam_from_cam_rgb, from calibrate depth-colour)");
  he->add_flag("--json", hand_eye.json, "Print JSON");
  he->callback([&action] { action = [] { return runHandEye(hand_eye); }; });
}

}  // namespace hipnav::cli
