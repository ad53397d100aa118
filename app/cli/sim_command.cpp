// hipnav-cli sim: renders a scenario into a recording plus its ground truth (truth.jsonl).
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>

#include "base/error.h"
#include "geometry/pose_json.h"
#include "commands.h"
#include "navigation/calibration.h"
#include "session/recording.h"
#include "sim/operating_room.h"
#include "setup/live_setup.h"
#include "sim/sim_source.h"
#include "sim/scenario.h"

namespace hipnav::cli {
namespace {

using geometry::rowMajorJson;

nlohmann::json truthLine(const sim::Truth& truth, const std::string& stream, std::uint64_t frame) {
  nlohmann::json targets = nlohmann::json::object();
  for (const auto& [name, pose] : truth.world_from_ir_target) targets[name] = rowMajorJson(pose);
  nlohmann::json occluders = nlohmann::json::object();
  for (const auto& [name, pose] : truth.world_from_occluder) occluders[name] = rowMajorJson(pose);
  nlohmann::json line = {{"t_s", truth.t_s},
                         {"frame", frame},
                         {"stream", stream},
                         {"world_from_femur", rowMajorJson(truth.world_from_femur)},
                         {"world_from_holo", rowMajorJson(truth.world_from_holo)},
                         {"world_from_anchor", rowMajorJson(truth.world_from_anchor)},
                         {"world_from_tof", rowMajorJson(truth.world_from_tof)},
                         {"world_from_pv", rowMajorJson(truth.world_from_pv)},
                         {"world_from_stereo_left", rowMajorJson(truth.world_from_stereo_left)},
                         {"world_from_cam", rowMajorJson(truth.world_from_cam)},
                         {"world_from_cam_rgb", rowMajorJson(truth.world_from_cam_rgb)},
                         {"world_from_ee", rowMajorJson(truth.world_from_ee)},
                         {"world_from_base", rowMajorJson(truth.world_from_base)},
                         {"world_from_marker2", rowMajorJson(truth.world_from_marker2)},
                         {"world_from_digitizer", rowMajorJson(truth.world_from_digitizer)},
                         {"world_from_ir_target", targets},
                         {"world_from_occluder", occluders},
                         {"cone_blocked", truth.cone_blocked},
                         {"hexapod_move", truth.hexapod_move},
                         {"settled", truth.settled}};
  if (truth.marker1_present) line["world_from_marker1"] = rowMajorJson(truth.world_from_marker1);
  if (truth.drill_present) {
    line["world_from_drill"] = rowMajorJson(truth.world_from_drill);
    line["world_from_cube"] = rowMajorJson(truth.world_from_cube);
    line["drill_phase"] = truth.drill_phase;
    if (!truth.drill_touching.empty()) line["drill_touching"] = truth.drill_touching;
  }
  if (truth.digitizer_present) {
    line["digitizer_tip_world_mm"] = {truth.digitizer_tip_world.x(), truth.digitizer_tip_world.y(),
                                      truth.digitizer_tip_world.z()};
    line["digitizer_fiducial"] = truth.digitizer_fiducial;
  }
  return line;
}

}  // namespace

SimRecorder::SimRecorder(const sim::SimSource& source, const sim::Scenario& scenario, const std::string& scenario_file,
                         const std::string& out_dir, const std::string& made_by, int color_jpeg_quality)
    : source_(source), out_dir_(out_dir) {
  session::RecordingOptions options;
  options.color_jpeg_quality = color_jpeg_quality;
  options.metadata_json = nlohmann::json{{"source", made_by},
                                         {"scenario", scenario.name},
                                         {"scenario_file", scenario_file},
                                         {"seed", scenario.seed},
                                         {"duration_s", scenario.duration_s},
                                         {"touch_fiducials", scenario.drill.enabled ? scenario.drill.touch_fiducials : std::vector<std::string>{}},
                                         {"calibration", navigation::rigCalibrationJson(setup::navigationRig(source.calibration()))}}
                              .dump();
  writer_ = std::make_unique<session::RecordingWriter>(out_dir, options);
  truth_.open(std::filesystem::path(out_dir) / "truth.jsonl");
  if (!truth_) throw FileError(out_dir + "/truth.jsonl", "cannot open for writing");
  for (const auto& stream : source.streams()) writer_->addStream(stream);
}

SimRecorder::~SimRecorder() = default;

double SimRecorder::append(const sensors::StreamFrame& item) {
  writer_->append(item.stream, *item.frame);
  const std::uint64_t sequence = sensors::headerOf(*item.frame).sequence;
  const double t = source_.frameTime(item.stream, sequence);
  truth_ << truthLine(source_.truth(t), item.stream, sequence).dump() << '\n';
  ++counts_[item.stream];
  return t;
}

void SimRecorder::close() {
  writer_->close();
  truth_.flush();
  if (!truth_) throw FileError(out_dir_ + "/truth.jsonl", "write failed");
}

std::string SimRecorder::summary() const {
  std::string text;
  for (const auto& [stream, count] : counts_) text += (text.empty() ? "" : ", ") + std::to_string(count) + " " + stream;
  return text;
}

CLI::Option* addColorJpegOption(CLI::App& command, int& quality) {
  return command.add_option("--color-jpeg", quality, "Store the colour streams as JPEG of this quality (1-100; lossy, a tenth of the size at 90); default: raw")
      ->check(CLI::Range(1, 100));
}

int runSim(const std::string& scenario_file, const std::string& out_dir, double duration_override, int color_jpeg_quality) {
  sim::LoadedScenario loaded = sim::loadScenario(scenario_file, resourceDir());
  for (const auto& w : loaded.warnings) std::cerr << "warning: " << w << '\n';
  sim::Scenario& scenario = loaded.scenario;
  if (duration_override > 0) scenario.duration_s = duration_override;
  sim::SimSource source(scenario, {/*realtime=*/false, scenario.duration_s});
  SimRecorder recorder(source, scenario, scenario_file, out_dir, "hipnav-cli sim", color_jpeg_quality);

  const bool progress = ::isatty(STDERR_FILENO) != 0;
  const auto start = std::chrono::steady_clock::now();
  // Lossless and in time order: the source renders as fast as the recording takes the frames.
  auto queue = source.subscribeAll(8, sensors::Overflow::block);
  source.start();
  std::uint64_t frames = 0;
  while (true) {
    auto item = queue->pop(std::chrono::seconds(1));
    if (!item) {
      if (queue->closed() && queue->size() == 0) break;  // the source finished (or failed: checked below)
      continue;  // rendering is slow, not over
    }
    const double t = recorder.append(*item);
    if (++frames % 50 == 0 && progress)
      std::cerr << "\rsim: " << std::fixed << std::setprecision(1) << t << " / " << scenario.duration_s << " s"
                << std::flush;
  }
  source.stop();
  if (source.state() != sensors::SourceState::finished)
    throw Error("simulator " + std::string(sensors::sourceStateName(source.state())) + ": " + source.failureMessage());
  recorder.close();
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (progress) std::cerr << "\r\033[K";
  std::cout << "sim: " << scenario.name << ": " << recorder.summary() << " frames, "
            << std::fixed << std::setprecision(1) << scenario.duration_s << " s simulated in " << elapsed << " s, into " << out_dir
            << " (session.hnrec, truth.jsonl)\n";
  return kExitOk;
}

void addSimCommand(CLI::App& app, Action& action) {
  static std::string scenario, out;
  static double duration = 0;
  static int color_jpeg = 0;
  CLI::App* sim = app.add_subcommand("sim", "Render a simulator scenario into a recording with ground truth");
  sim->add_option("SCENARIO", scenario, "Scenario file (.json), e.g. resources/scenarios/demo.json")->required();
  sim->add_option("--out", out, "Output recording folder (must not hold a recording)")->required();
  sim->add_option("--duration", duration, "Seconds to simulate (default: the scenario's)")->check(CLI::PositiveNumber);
  addColorJpegOption(*sim, color_jpeg);
  sim->callback([&action] { action = [] { return runSim(scenario, out, duration, color_jpeg); }; });
}

}  // namespace hipnav::cli
