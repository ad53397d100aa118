// hipnav-cli register (markerless femur registration and tracking on a recording's depth frames) and reg-eval
// (its poses against a simulator recording's truth).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <optional>
#include <nlohmann/json.hpp>
#include <sstream>

#include "base/error.h"
#include "base/json_reader.h"
#include "commands.h"
#include "devices/openni2/source.h"
#include "geometry/pose_json.h"
#include "plan/plan.h"
#include "registration/femur_tracker.h"
#include "robot/hand_eye_io.h"
#include "session/recording.h"
#include "setup/live_setup.h"

namespace hipnav::cli {
namespace {

using Clock = std::chrono::steady_clock;
constexpr double kDegPerRad = 180.0 / 3.14159265358979323846;

struct RegisterOptions {
  std::string recording;
  std::string source;              // instead of a recording: a live depth camera (openni2[:URI] or FILE.oni)
  double duration_s = 10;          // of the live camera's clock
  std::string camera_calibration;  // its intrinsics (default: its fields of view)
  std::string plan;
  std::string out;
  std::string roi;  // X,Y,Z,R in the camera frame (mm)
  std::string stream = "depth";
  std::string cache;
  std::string hand_eye;  // hipnav-hand-eye-calibration: follow the camera's motion from the robot stream
  int stride = 2;
  bool no_cache = false;
};

// The recording's flange poses (stream "robot"), in time order.
std::vector<std::pair<double, geometry::Rigid3>> readFlangePoses(const std::string& recording) {
  std::vector<std::pair<double, geometry::Rigid3>> poses;
  session::RecordingReader reader = session::RecordingReader::open(recording);
  while (auto record = reader.next())
    if (const auto* robot = std::get_if<sensors::RobotState>(record->frame.get()))
      poses.emplace_back(static_cast<double>(robot->header.device_time_ns) * 1e-9, robot->base_from_ee);
  std::sort(poses.begin(), poses.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  return poses;
}

// base_from_ee at t, interpolated between the bracketing flange poses (clamped at the ends).
geometry::Rigid3 flangeAt(const std::vector<std::pair<double, geometry::Rigid3>>& poses, double t) {
  const auto after = std::lower_bound(poses.begin(), poses.end(), t, [](const auto& p, double x) { return p.first < x; });
  if (after == poses.begin()) return poses.front().second;
  if (after == poses.end()) return poses.back().second;
  const auto before = after - 1;
  const double span = after->first - before->first;
  return geometry::interpolate(before->second, after->second, span > 0 ? (t - before->first) / span : 0.0);
}

registration::RoiSphere parseRoi(const std::string& text) {
  std::vector<double> v;
  std::stringstream in(text);
  for (std::string item; std::getline(in, item, ',');) {
    std::size_t used = 0;
    double x = 0;
    try {
      x = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != item.size()) throw InvalidInput("--roi '" + text + "': '" + item + "' is not a number");
    v.push_back(x);
  }
  if (v.size() != 4) throw InvalidInput("--roi '" + text + "': expected X,Y,Z,R (camera frame, mm)");
  registration::RoiSphere roi{{v[0], v[1], v[2]}, v[3]};
  try {
    roi.validate();
  } catch (const InvalidInput& e) {
    throw InvalidInput("--roi '" + text + "': " + e.what());
  }
  return roi;
}

// The depth frames register reads: a recording's stream in order, or every frame a live camera gives for
// duration_s of its own clock (a lossless subscription: a camera faster than the tracking loses frames at the
// device, counted there, never in between).
struct DepthFrames {
  std::string name;
  std::function<sensors::FramePtr()> next;  // null at the end
  std::function<void()> finish = [] {};     // throws what stopped a live camera
};

DepthFrames openDepthFrames(const RegisterOptions& o) {
  if (o.source.empty()) {
    auto reader = std::make_shared<session::RecordingReader>(session::RecordingReader::open(o.recording));
    return {o.recording, [reader, stream = o.stream]() -> sensors::FramePtr {
              while (auto record = reader->next())
                if (record->stream == stream) return record->frame;
              return nullptr;
            }};
  }
  devices::openni2::Openni2SourceOptions options = devices::openni2::parseOpenni2Spec(o.source);
  options.color = false;
  if (!o.camera_calibration.empty()) options.calibration = devices::openni2::loadDepthCameraCalibration(o.camera_calibration);
  auto source = std::make_shared<devices::openni2::Openni2Source>(options);
  auto queue = source->subscribe("depth", 4, sensors::Overflow::block);
  source->start();
  auto first_ns = std::make_shared<std::optional<std::int64_t>>();
  DepthFrames frames{o.source, [source, queue, first_ns, duration_ns = std::int64_t(o.duration_s * 1e9)]() -> sensors::FramePtr {
                       for (;;) {
                         auto item = queue->pop(std::chrono::seconds(1));
                         if (!item) {
                           if (queue->closed() && queue->size() == 0) return nullptr;
                           continue;  // a camera that stalls: its status says so; --duration counts its clock
                         }
                         const std::int64_t t = sensors::headerOf(*item->frame).device_time_ns;
                         if (!*first_ns) *first_ns = t;
                         if (t - **first_ns >= duration_ns) return nullptr;
                         return item->frame;
                       }
                     }};
  frames.finish = [source, spec = o.source] {
    source->stop();
    if (source->state() == sensors::SourceState::failed) throw Error(spec + ": " + source->failureMessage());
    for (const auto& s : source->statuses())
      std::cout << s.name << ": " << s.frames << " frames, " << s.dropped << " dropped by the device, " << s.openings
                << " opening" << (s.openings == 1 ? "" : "s") << '\n';
  };
  return frames;
}

int runRegister(const RegisterOptions& o) {
  const plan::LoadedPlan loaded = plan::loadPlan(o.plan.empty() ? planDir() / "demo.plan.json" : std::filesystem::path(o.plan));
  const registration::RoiSphere roi = parseRoi(o.roi);
  const auto prepared_at = Clock::now();
  const auto model = setup::prepareFemurForDepth(*loaded.model, loaded.plan.side, roi.radius_mm, o.no_cache ? std::filesystem::path() :
                                                         o.cache.empty() ? registration::defaultRegistrationCache() : std::filesystem::path(o.cache));
  std::cout << "femur model: " << model->surface().points.size() << " surface points, " << model->featurePointCount()
            << " descriptors" << (model->featuresFromCache() ? " (from the cache)" : "") << ", prepared in " << std::fixed
            << std::setprecision(0) << std::chrono::duration<double, std::milli>(Clock::now() - prepared_at).count() << " ms\n";
  registration::TrackerOptions options;
  options.stride = o.stride;
  options.global.budget_on_thread_cpu = true;  // offline: the same poses however loaded the machine is
  registration::FemurTracker tracker(model, roi, options);
  // With the hand-eye calibration, the camera's own motion (the arm's flange poses) is taken out before tracking.
  std::optional<geometry::Rigid3> ee_from_cam;
  std::vector<std::pair<double, geometry::Rigid3>> flange;
  std::optional<geometry::Rigid3> previous_base_from_cam;
  if (!o.hand_eye.empty()) {
    if (!o.source.empty()) throw InvalidInput("--hand-eye follows a recording's robot stream: a live camera alone has none");
    ee_from_cam = robot::loadHandEyeCalibration(o.hand_eye);
    flange = readFlangePoses(o.recording);
    if (flange.empty()) throw InvalidInput(o.recording + ": --hand-eye given, but the recording has no robot stream");
  }

  DepthFrames input = openDepthFrames(o);
  std::ofstream out(o.out);
  if (!out) throw FileError(o.out, "cannot open for writing");
  int frames = 0, valid = 0, globals = 0, global_ok = 0;
  double time_sum = 0, time_max = 0, global_ms_sum = 0;
  std::string last_state;
  while (const sensors::FramePtr frame = input.next()) {
    const auto* depth = std::get_if<sensors::DepthFrame>(frame.get());
    if (!depth) continue;
    double camera_moved_mm = 0;
    if (ee_from_cam) {
      const geometry::Rigid3 base_from_cam =
          flangeAt(flange, static_cast<double>(depth->header.device_time_ns) * 1e-9) * *ee_from_cam;
      if (previous_base_from_cam) {
        const geometry::Rigid3 moved = base_from_cam.inverse() * *previous_base_from_cam;
        camera_moved_mm = moved.translation().norm();
        if (camera_moved_mm > 1e-3 || moved.rotationAngle() > 1e-6) tracker.cameraMoved(moved);
      }
      previous_base_from_cam = base_from_cam;
    }
    const auto started = Clock::now();
    const registration::TrackingResult r = tracker.update(*depth);
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - started).count();
    const double t = static_cast<double>(depth->header.device_time_ns) * 1e-9;
    nlohmann::json line = {{"t_s", t}, {"frame", depth->header.sequence}, {"status", registration::trackingStateName(r.state)},
                           {"pose_valid", r.pose_valid}, {"fitness", r.fitness}, {"rmse_mm", r.rmse_mm},
                           {"iterations", r.iterations}, {"termination", r.termination}, {"global", r.global_run},
                           {"roi_points", r.roi_points}, {"time_ms", ms}};
    line["cam_from_femur"] = r.pose_valid ? geometry::rowMajorJson(r.cam_from_femur) : nlohmann::json(nullptr);
    if (r.obstacles) {
      line["occluded_fraction"] = r.obstacles->occluded_fraction;
      line["obstacle_points"] = r.obstacles->obstacle_points;
      if (r.obstacles->blocked())
        line["obstacle_centre_mm"] = {r.obstacles->obstacle_centre_mm.x(), r.obstacles->obstacle_centre_mm.y(), r.obstacles->obstacle_centre_mm.z()};
    } else {
      line["occluded_fraction"] = nullptr;
    }
    if (!r.reason.empty()) line["reason"] = r.reason;
    if (ee_from_cam) line["camera_moved_mm"] = camera_moved_mm;
    out << line.dump() << '\n';
    ++frames;
    valid += r.pose_valid;
    time_sum += ms;
    time_max = std::max(time_max, ms);
    if (r.global_run) {
      ++globals;
      global_ok += r.pose_valid;
      global_ms_sum += ms;
    }
    const std::string state = std::string(registration::trackingStateName(r.state)) + (r.reason.empty() ? "" : ": " + r.reason);
    if (state != last_state) {
      std::cout << std::fixed << std::setprecision(2) << t << " s  " << state << '\n';
      last_state = state;
    }
  }
  if (!out.flush()) throw FileError(o.out, "write failed");
  input.finish();
  if (frames == 0) throw InvalidInput(input.name + ": no '" + o.stream + "' depth frames");
  std::cout << std::fixed << std::setprecision(1) << "register: " << frames << " depth frames into " << o.out << "; pose valid in "
            << valid << " (" << 100.0 * valid / frames << " %); global registration " << global_ok << "/" << globals
            << " (mean " << (globals ? global_ms_sum / globals : 0) << " ms); time per frame mean " << time_sum / frames
            << " ms, max " << time_max << " ms\n";
  return kExitOk;
}

struct RegEvalOptions {
  std::string recording;
  std::string poses;
  std::string plan;
  std::string stream = "depth";
  bool json = false;
};

struct Summary {
  std::vector<double> v;
  nlohmann::json json() const {
    if (v.empty()) return {{"n", 0}};
    double mean = 0, sq = 0;
    for (double x : v) mean += x;
    mean /= double(v.size());
    for (double x : v) sq += (x - mean) * (x - mean);
    return {{"n", v.size()}, {"mean", mean}, {"sd", v.size() > 1 ? std::sqrt(sq / double(v.size() - 1)) : 0.0},
            {"max", *std::max_element(v.begin(), v.end())}};
  }
};

int runRegEval(const RegEvalOptions& o) {
  const plan::LoadedPlan loaded = plan::loadPlan(o.plan.empty() ? planDir() / "demo.plan.json" : std::filesystem::path(o.plan));
  const std::filesystem::path truth_file = std::filesystem::path(o.recording) / "truth.jsonl";
  std::ifstream truth_in(truth_file);
  if (!truth_in) throw FileError(truth_file.string(), "cannot open (reg-eval needs a simulator recording)");
  std::map<std::uint64_t, geometry::Rigid3> truth;  // frame -> cam_from_femur
  std::string text;
  for (int line_no = 1; std::getline(truth_in, text); ++line_no) {
    if (text.empty()) continue;
    const std::string where = truth_file.string() + ":" + std::to_string(line_no);
    const nlohmann::json j = parseJsonText(text, where);
    const JsonObjectReader r(j, where);
    if (r.string("stream") != o.stream) continue;
    truth[static_cast<std::uint64_t>(r.integer("frame"))] =
        geometry::readRowMajorPose(r.array("world_from_cam"), where, "world_from_cam").inverse() *
        geometry::readRowMajorPose(r.array("world_from_femur"), where, "world_from_femur");
  }
  std::ifstream in(o.poses);
  if (!in) throw FileError(o.poses, "cannot open");
  Summary rotation, translation, tre;
  int frames = 0, valid = 0, globals = 0, global_ok = 0, wrong = 0;
  Summary global_ms, tracking_ms;
  for (int line_no = 1; std::getline(in, text); ++line_no) {
    if (text.empty()) continue;
    const std::string where = o.poses + ":" + std::to_string(line_no);
    const nlohmann::json j = parseJsonText(text, where);
    const JsonObjectReader r(j, where);
    const auto frame = static_cast<std::uint64_t>(r.integer("frame"));
    const auto it = truth.find(frame);
    if (it == truth.end()) throw FormatError(where, "frame", "frame " + std::to_string(frame) + " is not in " + truth_file.string());
    ++frames;
    const bool global = r.boolean("global", false);
    (global ? global_ms : tracking_ms).v.push_back(r.number("time_ms"));
    if (!j.contains("cam_from_femur") || j["cam_from_femur"].is_null()) {
      globals += global;
      continue;
    }
    const geometry::Rigid3 estimate = geometry::readRowMajorPose(j["cam_from_femur"], where, "cam_from_femur");
    const geometry::Rigid3 error = it->second.inverse() * estimate;  // femur_true_from_femur_estimated
    const double tre_mm = (estimate * loaded.plan.entry_mm - it->second * loaded.plan.entry_mm).norm();
    ++valid;
    if (global) {
      ++globals;
      global_ok += tre_mm < 2.0;  // a success is a correct pose, not merely an accepted one
    }
    wrong += tre_mm >= 2.0;
    rotation.v.push_back(error.rotationAngle() * kDegPerRad);
    translation.v.push_back((estimate.translation() - it->second.translation()).norm());
    tre.v.push_back(tre_mm);
  }
  if (frames == 0) throw InvalidInput(o.poses + ": no poses");
  const nlohmann::json report = {
      {"frames", frames}, {"valid", valid}, {"tracking_rate", double(valid) / frames},
      {"global_registrations", globals}, {"global_success_rate", globals ? double(global_ok) / globals : 0.0},
      {"valid_but_wrong", wrong}, {"rotation_error_deg", rotation.json()}, {"translation_error_mm", translation.json()},
      {"tre_entry_mm", tre.json()}, {"global_time_ms", global_ms.json()}, {"tracking_time_ms", tracking_ms.json()}};
  if (o.json) {
    std::cout << report.dump(2) << '\n';
    return kExitOk;
  }
  auto line = [](const char* name, const nlohmann::json& s, const char* unit) {
    std::ostringstream l;
    l << "  " << std::left << std::setw(38) << name << std::right << std::fixed << std::setprecision(3);
    if (s["n"].get<int>() == 0) return l.str() + "n/a\n";
    l << "mean " << s["mean"].get<double>() << ", SD " << s["sd"].get<double>() << ", max " << s["max"].get<double>() << ' '
      << unit << " (n " << s["n"].get<int>() << ")\n";
    return l.str();
  };
  std::cout << "Registration of " << o.poses << " against " << truth_file.string() << "\n"
            << line("rotation error", report["rotation_error_deg"], "deg") << line("translation error", report["translation_error_mm"], "mm")
            << line("target registration error at entry", report["tre_entry_mm"], "mm") << std::setprecision(1) << std::fixed
            << "  tracking rate                         " << 100.0 * valid / frames << " % of " << frames << " frames\n"
            << "  global registration success           " << global_ok << "/" << globals << "\n"
            << "  valid poses off by 2 mm or more       " << wrong << "\n"
            << line("time per tracking frame", report["tracking_time_ms"], "ms") << line("time per global registration", report["global_time_ms"], "ms");
  return kExitOk;
}

}  // namespace

void addRegisterCommands(CLI::App& app, Action& action) {
  static RegisterOptions reg;
  CLI::App* r = app.add_subcommand("register", "Markerless femur registration and tracking on a recording's depth frames, or a live camera's");
  CLI::Option* dir = r->add_option("DIR", reg.recording, "Recording folder (or its session.hnrec)");
  CLI::Option* source = r->add_option("--source", reg.source, std::string("Instead: a live depth camera, ") + devices::openni2::kOpenni2SpecForm + " (docs/openni2.md)");
  dir->excludes(source);
  r->add_option("--duration", reg.duration_s, "With --source: seconds of the camera's clock")->capture_default_str()->check(CLI::PositiveNumber);
  r->add_option("--camera-calibration", reg.camera_calibration, "With --source: the camera's intrinsics (hipnav-depth-camera-calibration); default: its fields of view");
  r->add_option("--plan", reg.plan, "Plan (its femur model); default: the demo plan");
  r->add_option("--out", reg.out, "Poses, one JSON line per depth frame")->required();
  r->add_option("--roi", reg.roi, "Region of interest X,Y,Z,R in the depth camera's frame (mm), e.g. 0,0,700,70")->required();
  r->add_option("--stream", reg.stream, "Depth stream")->capture_default_str();
  r->add_option("--stride", reg.stride, "Use every n-th ROI pixel for tracking")->capture_default_str()->check(CLI::Range(1, 16));
  r->add_option("--cache", reg.cache, "Descriptor cache folder (default: ~/.cache/hipnav/registration)");
  r->add_flag("--no-cache", reg.no_cache, "Compute the model's descriptors without reading or writing a cache");
  r->add_option("--hand-eye", reg.hand_eye,
                "Hand-eye calibration (calibrate hand-eye --out): follow the robot-held camera's motion from the recording's "
                "robot stream, so tracking goes on while the arm moves");
  r->callback([&action] {
    if (reg.recording.empty() == reg.source.empty()) throw CLI::ValidationError("register", "give a recording DIR or --source (one of them)");
    action = [] { return runRegister(reg); };
  });

  static RegEvalOptions eval;
  CLI::App* e = app.add_subcommand("reg-eval", "Compare register's poses with a simulator recording's truth.jsonl");
  e->add_option("DIR", eval.recording, "Simulator recording folder (with truth.jsonl)")->required();
  e->add_option("--poses", eval.poses, "register's output")->required();
  e->add_option("--plan", eval.plan, "Plan whose entry point measures the target registration error; default: the demo plan");
  e->add_option("--stream", eval.stream, "Depth stream")->capture_default_str();
  e->add_flag("--json", eval.json, "Print every number as JSON");
  e->callback([&action] { action = [] { return runRegEval(eval); }; });
}

}  // namespace hipnav::cli
