#include "setup/live_setup.h"

#include <cstdlib>
#include <nlohmann/json.hpp>

#include "base/error.h"
#include "model/marker.h"
#include "navigation/calibration.h"
#include "plan/femur_anatomy.h"
#include "robot/hand_eye_io.h"
#include "session/recording.h"
#include "session/replay_source.h"
#include "sim/scenario.h"
#include "sim/live_arm.h"
#include "sim/sim_source.h"

namespace hipnav::setup {
namespace {

std::filesystem::path fromEnvironment(const char* variable, const std::filesystem::path& fallback) {
  const char* value = std::getenv(variable);
  return value && *value ? std::filesystem::path(value) : fallback;
}

bool hasStream(const session::RecordingReader& reader, const std::string& name) {
  for (const session::StreamSummary& s : reader.streams())
    if (s.info.name == name) return true;
  return false;
}

}  // namespace

std::shared_ptr<const registration::FemurModel> prepareFemurForDepth(const model::TriangleMesh& mesh, plan::Side side,
                                                                      double roi_radius_mm, const std::filesystem::path& cache_dir) {
  plan::AnatomyOptions anatomy_options;
  anatomy_options.side = side;
  const plan::FemurAnatomy anatomy = plan::analyzeFemur(mesh, anatomy_options);
  registration::FemurModelOptions options;
  options.region = {anatomy.head.centre_mm, roi_radius_mm + 30.0};
  return registration::FemurModel::prepare(mesh, options, cache_dir);
}

std::filesystem::path resourceDir() { return fromEnvironment("HIPNAV_RESOURCE_DIR", std::filesystem::path(HIPNAV_SOURCE_DIR) / "resources"); }
std::filesystem::path planDir() { return fromEnvironment("HIPNAV_PLAN_DIR", std::filesystem::path(HIPNAV_SOURCE_DIR) / "plans"); }

navigation::RigCalibration navigationRig(const sim::RigCalibration& c) {
  navigation::RigCalibration rig{c.holo_from_tof, c.holo_from_pv, c.holo_from_stereo_left, c.cam_from_cam_rgb, c.base_from_marker2, {}, c.sigma};
  return rig;
}

void applyHandEyeCalibration(navigation::RigCalibration& rig, const std::filesystem::path& file) {
  rig.ee_from_cam = robot::loadHandEyeCalibration(file);
  if (const auto sigma = robot::loadHandEyePredictedError(file)) rig.sigma["ee_from_cam"] = *sigma;
}

OpenedSession openSession(const SessionRequest& request, const plan::Plan& plan) {
  const std::filesystem::path source = request.source.empty() ? resourceDir() / "scenarios/navigate-ir.json" : std::filesystem::path(request.source);
  navigation::NavigatorOptions options;
  options.femur_target = model::loadIrTarget(resourceDir() / "tools/ir_target_femur.json");
  options.cube = model::loadMarker(resourceDir() / "tools/drill_cube.json");
  options.marker2 = model::loadMarker(resourceDir() / "tools/marker2.json");
  OpenedSession opened;
  std::unique_ptr<sensors::Source> src;
  navigation::RigCalibration rig;
  const bool simulated = source.extension() == ".json";
  bool depth_possible = false, ir_sensor = false;  // for FemurTracking::automatic
  bool drill_pivots = false;                        // the simulated operator calibrates the drill in the session
  std::filesystem::path scenario_hand_eye;          // the scenario's hand-eye calibration of its camera mount
  std::filesystem::path scenario_rig;               // and its lab's rig calibration file
  std::shared_ptr<robot::RobotArm> live_arm;       // an arm the workstation commands
  if (simulated) {
    const sim::LoadedScenario loaded = sim::loadScenario(source, resourceDir());
    const sim::Scenario& scenario = loaded.scenario;
    depth_possible = scenario.depth_camera.enabled && scenario.robot.enabled;
    ir_sensor = scenario.tof.enabled || scenario.stereo.enabled;
    options.ir_sensor = scenario.stereo.enabled ? navigation::IrSensor::stereo : navigation::IrSensor::tof;
    for (const sim::IrTargetPlacement& t : scenario.ir_targets)
      if (t.on_drill) options.drill_target = t.definition;
    options.touch_fiducials = scenario.drill.touch_fiducials;
    drill_pivots = scenario.drill.enabled && scenario.drill.pivot_s > 0 && scenario.drill.spin_s > 0;
    scenario_hand_eye = scenario.robot.hand_eye_calibration;
    scenario_rig = scenario.rig_calibration;
    auto sim_source = std::make_unique<sim::SimSource>(
        scenario, sim::SimSourceOptions{.realtime = !request.lockstep, .duration_s = 0, .paced = request.lockstep});
    live_arm = sim_source->liveArm();
    if (auto arm = std::dynamic_pointer_cast<sim::LiveArm>(live_arm)) {
      const geometry::Rigid3 ee_from_cam = scenario.robot.ee_from_cam;  // the true camera mount: the hand pushes it
      opened.push_camera = [arm, ee_from_cam](const Eigen::Vector3d& force, const Eigen::Vector3d& torque) {
        const Eigen::Matrix3d base_from_cam = (arm->model().forward(arm->state().position_rad) * ee_from_cam).rotationMatrix();
        arm->setExternalWrench({base_from_cam * force, base_from_cam * torque});
      };
    }
    rig = navigationRig(sim_source->calibration());
    src = std::move(sim_source);
    opened.description = "simulator: " + scenario.name;
  } else {
    if (request.lockstep) throw InvalidInput(source.string() + ": lockstep is for a simulator scenario, not a recording");
    const session::RecordingReader reader = session::RecordingReader::open(source);
    rig = navigation::rigCalibrationFromMetadata(reader.metadataJson(), source.string());
    options.ir_sensor = hasStream(reader, "tof") ? navigation::IrSensor::tof : navigation::IrSensor::stereo;
    depth_possible = hasStream(reader, "depth") && hasStream(reader, "robot");
    ir_sensor = hasStream(reader, "tof") || hasStream(reader, "stereo_ir");
    options.drill_target = model::loadIrTarget(resourceDir() / "tools/ir_target_drill.json");
    src = std::make_unique<session::ReplaySource>(source, session::ReplayOptions{session::ReplayPacing::recorded, request.speed});
    opened.description = "recording: " + source.string();
  }
  // The drill is calibrated in the session (the operator's pivot, spin and calibrated) unless a file is given; the
  // navigator refuses a file made with another marker. No demo file: a scenario may mount its drill otherwise.
  if (!request.drill_calibration.empty()) {
    options.drill_calibration = navigation::loadDrillCalibration(request.drill_calibration);
    // A cube's calibration where the drill also carries an IR target: the cube tracks it.
    if (options.drill_target && options.drill_calibration->marker != options.drill_target->name) options.drill_target.reset();
  } else {
    opened.description += drill_pivots ? " (drill: calibrated in the session)"
                                       : " (drill not calibrated: say pivot, spin, calibrated, or give a calibration file)";
  }
  const bool depth = request.femur == FemurTracking::depth_camera || (request.femur == FemurTracking::automatic && depth_possible && !ir_sensor);
  if (depth) {
    if (!depth_possible) throw InvalidInput(source.string() + ": the depth camera's femur tracking needs depth and robot streams");
    options.femur_source = guidance::FemurSource::depth_camera;
    // Given, or the scenario's own (made for its camera mount); a recording may carry one in its metadata.
    const std::filesystem::path hand_eye = !request.hand_eye.empty() ? request.hand_eye : scenario_hand_eye;
    if (!hand_eye.empty()) applyHandEyeCalibration(rig, hand_eye);
    if (!rig.ee_from_cam)
      throw InvalidInput(source.string() + ": the depth path needs a hand-eye calibration of this camera mount (--hand-eye FILE, "
                         "from hipnav-cli calibrate hand-eye --views; the source names none)");
    const model::TriangleMesh mesh = model::loadMesh(plan.model_path, plan::toMillimetres(plan.model_units));
    options.femur_model = prepareFemurForDepth(mesh, plan.side, kDefaultRoiRadiusMm, registration::defaultRegistrationCache());
    // In lockstep the session is the same however loaded the machine is, the registration's search included.
    options.femur_tracker.global.budget_on_thread_cpu = request.lockstep;
    options.marker1 = model::loadMarker(resourceDir() / "tools/marker1.json");
    opened.description += " (femur: depth camera)";
  }
  // The lab's own calibrations (calibrate marker2, pv, ...) over the source's: given, or the scenario's.
  const std::filesystem::path rig_file = !request.rig_calibration.empty() ? request.rig_calibration : scenario_rig;
  if (!rig_file.empty()) {
    navigation::applyRigCalibrationUpdate(rig, navigation::loadRigCalibrationUpdate(rig_file));
    opened.description += " (rig: " + rig_file.filename().string() + ")";
  }
  opened.femur_source = options.femur_source;
  opened.arm = live_arm;
  if (!depth) opened.ir_targets.push_back(options.femur_target);
  if (options.drill_target) opened.ir_targets.push_back(*options.drill_target);
  opened.recording_metadata_json =
      nlohmann::json{{"source", "hipnav"}, {"session", opened.description}, {"calibration", navigation::rigCalibrationJson(rig)}}.dump();
  auto navigator = std::make_unique<navigation::Navigator>(plan, rig, options);
  navigation::LiveSessionOptions session_options;
  session_options.auto_operate = request.auto_operate;
  if (request.lockstep) {
    session_options.frame_clock = true;
    session_options.lossless = true;
    session_options.queue_capacity = 1;
  }
  auto* lockstep_sim = request.lockstep ? dynamic_cast<sim::SimSource*>(src.get()) : nullptr;
  opened.session = std::make_unique<navigation::LiveSession>(std::move(src), std::move(navigator), session_options);
  if (lockstep_sim) {
    // One frame in flight: the next is rendered once the navigator is done with the last (and the arm has its reply).
    navigation::LiveSession* session = opened.session.get();
    lockstep_sim->setFrameGate([session](std::uint64_t published, std::stop_token stop) { return session->waitProcessed(published, stop); });
  }
  if (depth && live_arm) {
    opened.session->setViewKeeper(std::make_unique<navigation::ViewKeeper>(live_arm, *rig.ee_from_cam, options.femur_model->bounds()));
    opened.description += " (the arm keeps the view free)";
  }
  return opened;
}

}  // namespace hipnav::setup
