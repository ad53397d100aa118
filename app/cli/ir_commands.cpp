// hipnav-cli track-ir (IR marker targets in a recording's ToF frames) and ir-eval (their accuracy against a
// simulator recording's truth.jsonl).
#include <algorithm>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>

#include "base/error.h"
#include "base/json_reader.h"
#include "commands.h"
#include "geometry/pose_json.h"
#include "session/recording.h"
#include "tracking/ir/ir_evaluation.h"
#include "tracking/ir/stereo_tracker.h"
#include "tracking/ir/tof_tracker.h"

namespace hipnav::cli {
namespace {

using tracking::ir::IrMethod;
using tracking::ir::TargetStatus;

struct TrackOptions {
  std::string recording;
  std::string stream;
  std::string sensor = "tof";
  std::string method = "rigid";
  std::vector<std::string> targets;
  std::string out;
};

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

int runTrackIr(const TrackOptions& o) {
  const bool stereo = o.sensor == "stereo";
  std::vector<model::IrTargetDefinition> targets;
  for (const auto& file : o.targets) targets.push_back(model::loadIrTarget(file));
  tracking::ir::TofTrackerOptions options;
  options.method = o.method == "lines" ? IrMethod::lines : IrMethod::rigid;
  tracking::ir::TofTargetTracker tof_tracker(targets, options);
  tracking::ir::StereoTrackerOptions stereo_options;
  stereo_options.method = options.method;
  tracking::ir::StereoTargetTracker stereo_tracker(targets, stereo_options);

  session::RecordingReader reader = session::RecordingReader::open(o.recording);
  const sensors::StreamKind kind = stereo ? sensors::StreamKind::stereo_ir : sensors::StreamKind::tof;
  std::string stream = o.stream;
  if (stream.empty())
    for (const auto& s : reader.streams())
      if (s.info.kind == kind) {
        stream = s.info.name;
        break;
      }
  if (stream.empty()) throw InvalidInput(o.recording + ": no " + std::string(sensors::streamKindName(kind)) + " stream to track in");
  std::ofstream out(o.out);
  if (!out) throw FileError(o.out, "cannot open for writing");

  std::map<std::string, int> ok_frames;
  std::vector<double> times[5];
  int frames = 0;
  while (auto record = reader.next()) {
    if (record->stream != stream) continue;
    const auto* tof = std::get_if<sensors::TofFrame>(record->frame.get());
    const auto* pair = std::get_if<sensors::StereoIrFrame>(record->frame.get());
    if (stereo ? !pair : !tof) throw FormatError(o.recording, stream, std::string("not a ") + (stereo ? "stereo IR" : "ToF") + " stream");
    const auto result = stereo ? stereo_tracker.track(*pair) : tof_tracker.track(*tof);
    const sensors::FrameHeader& header = sensors::headerOf(*record->frame);
    ++frames;
    const auto& t = result.times;
    const double step[5] = {t.binarize_ms, t.blobs_ms, t.unproject_ms, t.reconstruct_ms, t.total_ms};
    for (int i = 0; i < 5; ++i) times[i].push_back(step[i]);
    for (const auto& pose : result.targets) {
      nlohmann::json line = {{"t_s", static_cast<double>(header.device_time_ns) * 1e-9},
                             {"frame", header.sequence},
                             {"stream", stream},
                             {"target", pose.target},
                             {"status", tracking::ir::targetStatusName(pose.status)}};
      if (!pose.reason.empty()) line["reason"] = pose.reason;
      if (pose.spheres_used >= 3) {
        line[o.sensor + "_from_target"] = geometry::rowMajorJson(pose.sensor_from_target);
        line["rms_mm"] = pose.rms_mm;
        line["spheres"] = pose.spheres_used;
        line["predicted_error_mm"] = pose.predicted_error_mm;
        line["predicted_rotation_deg"] = pose.predicted_rotation_deg;
        if (!pose.hidden_sphere.empty()) line["hidden_sphere"] = pose.hidden_sphere;
      }
      line["times_ms"] = {{"binarize", t.binarize_ms}, {"blobs", t.blobs_ms}, {"unproject", t.unproject_ms},
                          {"reconstruct", t.reconstruct_ms}, {"total", t.total_ms}};
      out << line.dump() << '\n';
      if (pose.status == TargetStatus::ok) ++ok_frames[pose.target];
    }
  }
  out.flush();
  if (!out) throw FileError(o.out, "write failed");
  if (frames == 0) throw FormatError(o.recording, stream, "no frames in this stream");
  std::cout << "track-ir: " << frames << " frames of '" << stream << "', method " << o.method << ", into " << o.out << '\n';
  for (const auto& target : targets)
    std::cout << "  " << std::left << std::setw(20) << target.name << std::right << std::setw(6) << ok_frames[target.name]
              << " ok (" << std::fixed << std::setprecision(1)
              << (frames ? 100.0 * ok_frames[target.name] / frames : 0.0) << " %)\n";
  std::cout << std::setprecision(3) << "  median ms per frame: binarize " << median(times[0]) << ", blobs "
            << median(times[1]) << ", unproject " << median(times[2]) << ", reconstruct " << median(times[3])
            << ", total " << median(times[4]) << '\n';
  return kExitOk;
}

struct EvalOptions {
  std::string recording;
  std::string poses;
  std::string target;
  std::string stream = "tof";
  bool json = false;
};

// track-ir's poses of one target (the file's first when none is named), each with its frame's time.
struct TimedPose {
  tracking::ir::MeasuredPose pose;
  double t_s = 0;
};
std::vector<TimedPose> readMeasuredPoses(const EvalOptions& o, std::string& target) {
  std::vector<TimedPose> measured;
  std::string sensor_key;
  std::ifstream in(o.poses);
  if (!in) throw FileError(o.poses, "cannot open");
  std::string text;
  for (int line_no = 1; std::getline(in, text); ++line_no) {
    if (text.empty()) continue;
    const std::string where = "line " + std::to_string(line_no);
    const nlohmann::json j = parseJsonText(text, o.poses + ":" + std::to_string(line_no));
    const JsonObjectReader r(j, o.poses, where);
    const std::string name = r.string("target");
    if (r.has("stream") && r.string("stream") != o.stream)
      r.fail("stream", "the poses come from stream '" + r.string("stream") + "'; evaluate them with --stream " + r.string("stream"));
    if (target.empty()) target = name;
    if (name != target) continue;
    TimedPose m;
    m.pose.frame = static_cast<std::uint64_t>(r.integer("frame"));
    m.t_s = r.number("t_s");
    m.pose.ok = r.string("status") == "ok";
    if (m.pose.ok) {
      for (const auto& [key, value] : j.items())
        if (key.size() > 12 && key.substr(key.size() - 12) == "_from_target") sensor_key = key;
      if (sensor_key.empty()) r.fail("status", "ok without a *_from_target pose");
      m.pose.sensor_from_target = geometry::readRowMajorPose(j.at(sensor_key), o.poses, r.fieldPath(sensor_key));
    }
    measured.push_back(m);
  }
  if (target.empty()) throw FormatError(o.poses, "", "no poses");
  return measured;
}

// The simulator's truth of the target in the stream's frames, by frame time.
std::map<double, tracking::ir::TruePose> readTruePoses(const EvalOptions& o, const std::string& target) {
  const std::filesystem::path truth_file = std::filesystem::path(o.recording) / "truth.jsonl";
  std::ifstream in(truth_file);
  if (!in) throw FileError(truth_file.string(), "cannot open (ir-eval needs a simulator recording)");
  std::map<double, tracking::ir::TruePose> truth;
  std::string text;
  for (int line_no = 1; std::getline(in, text); ++line_no) {
    if (text.empty()) continue;
    const nlohmann::json j = parseJsonText(text, truth_file.string() + ":" + std::to_string(line_no));
    const JsonObjectReader r(j, truth_file.string(), "line " + std::to_string(line_no));
    if (r.string("stream") != o.stream) continue;
    const auto& targets = j.at("world_from_ir_target");
    if (!targets.contains(target)) throw FormatError(truth_file.string(), r.fieldPath("world_from_ir_target"), "no target '" + target + "'");
    // The stereo pair's poses are in its left camera's frame.
    const std::string truth_key = o.stream == "stereo_ir" ? "world_from_stereo_left" : "world_from_" + o.stream;
    const geometry::Rigid3 world_from_sensor = geometry::readRowMajorPose(j.at(truth_key), truth_file.string(), r.fieldPath(truth_key));
    const geometry::Rigid3 world_from_target = geometry::readRowMajorPose(targets.at(target), truth_file.string(), r.fieldPath("world_from_ir_target"));
    tracking::ir::TruePose t;
    t.frame = static_cast<std::uint64_t>(r.integer("frame"));
    t.sensor_from_target = world_from_sensor.inverse() * world_from_target;
    t.hexapod_move = r.integer("hexapod_move");
    t.settled = r.boolean("settled", true);
    truth[r.number("t_s")] = t;
  }
  return truth;
}

int runIrEval(const EvalOptions& o) {
  std::string target = o.target;
  const std::vector<TimedPose> timed = readMeasuredPoses(o, target);
  const std::map<double, tracking::ir::TruePose> truth_by_time = readTruePoses(o, target);
  std::vector<tracking::ir::TruePose> truth;
  for (const auto& [t_s, pose] : truth_by_time) truth.push_back(pose);
  // Each pose against the truth of its frame's time (within 0.5 ms; frames are 11 ms or more apart): a capture of a
  // live run numbers its frames from its own start.
  std::vector<tracking::ir::MeasuredPose> measured;
  constexpr double kToleranceS = 0.5e-3;
  for (const TimedPose& m : timed) {
    const auto it = truth_by_time.lower_bound(m.t_s - kToleranceS);
    if (it == truth_by_time.end() || it->first > m.t_s + kToleranceS) continue;
    measured.push_back(m.pose);
    measured.back().frame = it->second.frame;
  }
  const tracking::ir::IrEvaluation e = tracking::ir::evaluateIrTracking(measured, truth);
  auto stats = [](const tracking::ir::ErrorStats& s) {
    return nlohmann::json{{"mean", s.mean}, {"sd", s.sd}, {"max", s.max}, {"n", s.n}};
  };
  if (o.json) {
    std::cout << nlohmann::json{{"target", target},
                                {"frames", e.frames},
                                {"tracked", e.tracked},
                                {"detection_rate", e.detectionRate()},
                                {"displacement_error_mm", stats(e.displacement_mm)},
                                {"translation_error_mm", stats(e.translation_mm)},
                                {"rotation_error_deg", stats(e.rotation_deg)}}
                     .dump(2)
              << '\n';
    return kExitOk;
  }
  auto row = [](const char* name, const tracking::ir::ErrorStats& s) {
    std::cout << "  " << std::left << std::setw(34) << name << std::right << std::fixed << std::setprecision(3)
              << std::setw(9) << s.mean << std::setw(9) << s.sd << std::setw(9) << s.max << std::setw(7) << s.n << '\n';
  };
  std::cout << "ir-eval: target " << target << ", " << e.tracked << " of " << e.frames << " frames tracked ("
            << std::fixed << std::setprecision(1) << 100 * e.detectionRate() << " %)\n"
            << "  " << std::left << std::setw(34) << "error" << std::right << std::setw(9) << "mean" << std::setw(9)
            << "SD" << std::setw(9) << "max" << std::setw(7) << "n" << '\n';
  row("displacement per hexapod move (mm)", e.displacement_mm);
  row("position per frame (mm)", e.translation_mm);
  row("rotation per frame (deg)", e.rotation_deg);
  return kExitOk;
}

}  // namespace

void addIrCommands(CLI::App& app, Action& action) {
  static TrackOptions track;
  CLI::App* t = app.add_subcommand("track-ir", "Track IR marker targets in a recording's ToF frames");
  t->add_option("DIR", track.recording, "Recording folder (or its session.hnrec)")->required();
  t->add_option("--sensor", track.sensor, "tof (default) or stereo (the stereo_ir pair; poses in its left camera)")
      ->check(CLI::IsMember({"tof", "stereo"}));
  t->add_option("--method", track.method, "rigid (default) or lines (the seed's reconstruction)")
      ->check(CLI::IsMember({"rigid", "lines"}));
  t->add_option("--target", track.targets, "IR target definition files (default: the femur's and the drill's)");
  t->add_option("--stream", track.stream, "Stream to track (default: the first ToF stream)");
  t->add_option("--out", track.out, "Output poses, one JSON line per frame and target")->required();
  t->callback([&action] {
    action = [] {
      if (track.targets.empty())  // found when the command runs: a missing data folder is then a message, not an abort
        track.targets = {(resourceDir() / "tools/ir_target_femur.json").string(), (resourceDir() / "tools/ir_target_drill.json").string()};
      return runTrackIr(track);
    };
  });

  static EvalOptions eval;
  CLI::App* e = app.add_subcommand("ir-eval", "Compare track-ir poses with a simulator recording's truth.jsonl");
  e->add_option("DIR", eval.recording, "Simulator recording folder (with truth.jsonl)")->required();
  e->add_option("--poses", eval.poses, "track-ir output")->required();
  e->add_option("--target", eval.target, "Target to evaluate (default: the first in the poses)");
  e->add_option("--stream", eval.stream, "Sensor stream the poses came from: tof (default) or stereo_ir");
  e->add_flag("--json", eval.json, "Print JSON");
  e->callback([&action] { action = [] { return runIrEval(eval); }; });
}

}  // namespace hipnav::cli
