// Simulator scenarios: JSON, version 1 (docs/scenario-format.md). A scenario names only what differs from the
// defaults below.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "geometry/pose_covariance.h"
#include "geometry/rigid3.h"
#include "model/ir_target.h"
#include "model/marker.h"

namespace hipnav::sim {

constexpr int kScenarioFormatVersion = 1;

struct Keyframe {
  double t_s = 0;
  geometry::Rigid3 world_from_femur;
};

struct MotionSpec {
  enum class Kind { static_pose, gentle, hexapod_translations, keyframes } kind = Kind::static_pose;
  // gentle: a slow sway, as breathing and the surgeon's pressure move a leg.
  double amplitude_mm = 3.0;
  double period_s = 6.0;
  // hexapod-translations (the first seed's experiment): moves_per_axis steps along x, y, z, then as many combined.
  double step_mm = 2.0;
  int moves_per_axis = 10;
  double dwell_s = 0.5;  // held still after each move (where the tracker is evaluated)
  double move_s = 0.3;   // duration of each move
  std::vector<Keyframe> keyframes;  // world_from_femur, interpolated (slerp + lerp)
};

// A target on the femur (its sphere plane facing anteriorly, x along the femur's superior axis) or on the drill
// (facing the drill's -y, where the cube rides; x along the drill's axis).
struct IrTargetPlacement {
  model::IrTargetDefinition definition;
  std::filesystem::path definition_file;
  bool on_drill = false;
  Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();  // its origin in the femur's (or the drill's) frame
  // Its whole pose in that frame, instead of position_mm with the default axes (a femur target facing anteriorly, a
  // drill target facing the drill's -y).
  std::optional<geometry::Rigid3> parent_from_target;
};

struct TofSpec {
  bool enabled = true;
  std::string sensor = "hololens1";  // hololens1 (448x450, 30 Hz, 8-bit) or hololens2 (512x512, 45 Hz, 16-bit)
  double rate_hz = 0;                // 0: the sensor's rate; lower to model a headset that drops frames
  double distance_mm = 600;          // from the sensor to the femur target
  double depth_noise_mm = 1.5;       // 1-sigma range noise at 600 mm, growing linearly with range
  int spurious_reflections = 4;      // small specular spots per frame (instruments, drapes)
  double saturated_invalid_fraction = 0.25;  // saturated sphere pixels whose depth is invalid (0)
  double flying_pixel_fraction = 1.0;        // sphere-edge pixels that mix sphere and background depth
};

// The headset's two front cameras as an IR stereo pair, the spheres lit by an IR emitter beside them.
struct StereoSpec {
  bool enabled = false;
  // "pinhole": two 640 x 480 landscape pinholes; "hololens2": its front VLC pair as hl2ss's client turns them
  // upright, 480 x 640 each (the hl2ss emulator serves them sideways, as the headset does).
  std::string sensor = "pinhole";
  double baseline_mm = 100;   // right camera along the left camera's +x
  double focal_px = 450;      // each camera's, in pixels
  double rate_hz = 30;
  double noise = 2.0;         // grey-level noise (8-bit) of the dark background
  int spurious_reflections = 2;  // per camera and frame
};

// A digitizer arm (MicroScribe-like) touching the plan's fiducials one after the other, as in post-operative review.
struct DigitizerSpec {
  bool enabled = false;
  std::filesystem::path plan;  // whose fiducials are touched (default: plans/demo.plan.json)
  double noise_mm = 0.23;      // 3-D RMS of each sample (the seed study's MicroScribe accuracy)
  double rate_hz = 20;
  double start_s = 0.5;        // first touch
  double dwell_s = 1.0;        // on each fiducial; the button is pressed halfway
  double move_s = 0.5;         // between fiducials
};

struct DepthCameraSpec {
  bool enabled = true;
  double distance_mm = 700;              // from the camera to the femoral head
  double rate_hz = 30;
  double noise_coefficient_per_mm = 1.6e-6;  // sigma_z = k z^2 (Khoshelham & Elberink 2012: ~4 cm at 5 m)
  double quantisation_at_5m_mm = 70;     // depth step grows with z^2 (same source: ~7 cm at 5 m)
  double grazing_limit_deg = 78;         // no return beyond this incidence angle
  double missing_fraction = 0.01;        // random dropouts
};

// A colour camera: the depth camera's RGB camera (cam_rgb) or the headset's photo-video camera (pv). Rendered by
// rasterisation with `samples_per_pixel` samples per pixel in an n-rooks pattern (every sample on its own row
// and column, so no edge direction is aliased to the pixel grid), then optics blur and sensor noise.
struct ColorCameraSpec {
  bool enabled = true;
  int width = 640;
  int height = 480;
  double focal_px = 525;
  double rate_hz = 30;
  int samples_per_pixel = 4;
  double blur_px = 0.6;  // Gaussian sigma of the optics' blur
  double noise = 2.0;    // sensor noise sigma, grey levels of 255
};

// The drill: a guide-wire bit (tip at the drill frame's origin, axis +z = the drilling direction) on a body that
// carries the marker cube. The surgeon's script, in the femur frame: hold it away, approach the planned entry
// while turning it onto the planned direction, hold, then drill in.
struct DrillSpec {
  bool enabled = true;
  std::filesystem::path plan;          // whose entry and direction are approached (default: plans/demo.plan.json)
  model::MarkerDefinition cube;
  std::filesystem::path cube_file;     // default: resources/tools/drill_cube.json
  geometry::Rigid3 drill_from_cube;    // where the cube is clamped (the truth pivot calibration recovers)
  double start_s = 1.0;
  double approach_s = 8.0;
  double hold_s = 3.0;
  double advance_mm = 0;      // drilled depth after the hold
  double advance_s = 4.0;
  double start_distance_mm = 120;  // tip back from the entry along the planned axis
  double start_offset_mm = 40;     // and off it, laterally
  double start_angle_deg = 25;     // axis away from the planned direction
  double final_offset_mm = 1.0;    // the residual once aligned: tip to entry
  double final_angle_deg = 1.0;    // and axis to direction
  double tremor_mm = 0.15;         // hand tremor (about 8 Hz), on the tip
  double tremor_deg = 0.15;        // and on the axis
  // Preparation before the approach, in this order from prepare_s: pivot the tip in a divot fixed in the room
  // (where the start pose puts the tip), the axis circling a cone of pivot_deg, for pivot_s (0: no pivot); spin the
  // drill about its bit by +-spin_deg in the same divot for spin_s (0: no spin); touch the named fiducials of the
  // plan with the tip, in this order, resting touch_dwell_s on each and moving touch_move_s to, between and back
  // from them. The approach (start_s) begins after the preparation.
  double prepare_s = 0.5;
  double pivot_s = 0;
  double pivot_deg = 20;
  double spin_s = 0;
  double spin_deg = 60;
  std::vector<std::string> touch_fiducials;
  double touch_dwell_s = 1.0;
  double touch_move_s = 1.0;
  double preparationEnd_s() const;  // 0 when there is no preparation
};

// Something passing between the depth camera and the femur (a hand, an instrument), along the camera's x axis
// through the point `position` of the way from the femoral head to the camera.
struct OccluderSpec {
  std::string kind = "hand";  // hand (palm and forearm) or instrument (a 12 mm rod)
  double start_s = 5.0;
  double duration_s = 3.0;
  double travel_mm = 300;
  double position = 0.5;
  double hold_s = 0;  // stops for this long half way (an assistant's hand held in the view), then goes on
};

struct MarkerPlacement {
  bool enabled = true;
  model::MarkerDefinition definition;
  std::filesystem::path definition_file;
  double removed_s = -1;  // marker1 is taken away from then on (-1: never)
};

// The headset: where it looks. It first glances at marker2 for `glance_marker2_s` (0: never), turns in turn_s,
// then looks at the femur's IR targets.
struct HeadsetSpec {
  double glance_marker2_s = 0;
  // The surgeon watches the drill while preparing it (pivot, spin, touches: where the tool rests at the start of
  // the preparation), then turns to the site; after the marker2 glance when there is one.
  bool watch_drill_preparation = false;
  double turn_s = 1.0;
  // The headset's own pose (stream "headset": anchor_from_holo, as its inside-out tracking reports it against the
  // spatial anchor it placed at start-up), with its jitter (0 rate: no stream).
  double pose_rate_hz = 60;
  double pose_noise_mm = 0.1;
  double pose_noise_deg = 0.02;
};

// The surgeon pushing the robot-held camera into place (hand guiding, the seed's stage 1): a force and torque at
// the flange along the camera's own axes (x right, y down, z along the view), felt from start_s for duration_s.
// The arm is compliant from the push's start until it has settled (0.5 s after its end), then holds.
struct ArmPush {
  double start_s = 0;
  double duration_s = 1;
  Eigen::Vector3d force_n = Eigen::Vector3d::Zero();
  Eigen::Vector3d torque_nm = Eigen::Vector3d::Zero();
  static constexpr double kSettleS = 0.5;
  bool compliantAt(double t_s) const { return t_s >= start_s && t_s < start_s + duration_s + kSettleS; }
  bool pushingAt(double t_s) const { return t_s >= start_s && t_s < start_s + duration_s; }
};

struct RobotSpec {
  bool enabled = true;         // publishes its flange pose (stream "robot")
  double rate_hz = 50;
  geometry::Rigid3 ee_from_cam;  // hand-eye: the camera on the flange (what hand-eye calibration recovers)
  // The simulated LBR iiwa 14 (core/robot) holds the camera: the robot stream carries its joints. With
  // avoid_occlusion it moves the camera to a free view when an occluder enters the cone (docs/robot.md). Off (the
  // default): the camera stays still, as before.
  bool arm = false;
  bool avoid_occlusion = false;
  // control "workstation": the arm is not scripted but commanded live by the workstation (OperatingRoom::liveArm();
  // live runs only: the frames then depend on its commands). "scenario" (the default): simulated once beforehand.
  bool workstation_control = false;
  double arm_velocity_scale = 0.5;  // of the joint speed limits
  // The sphere about the femoral head the avoidance keeps in view: the registration's cone ends at the prepared
  // femur's bounds (its ROI radius + 30 mm, so 100 mm with the usual 70 mm ROI).
  double avoid_femur_radius_mm = 100;
  std::vector<ArmPush> pushes;  // hand guiding (needs the arm)
  // Calibration views (count > 0; the arm under the scenario's control): from start_s the arm takes the camera to
  // `count` views of the board (marker1 on the table, or marker2 on the base), their directions within cone_deg of its normal, distance_mm
  // +-distance_jitter_mm away, rolled within +-roll_deg (drawn with seed), holding each for dwell_s once there, and
  // finally back to its start view. What `hipnav-cli calibrate hand-eye --views` calibrates from.
  struct HandEyeViews {
    int count = 0;
    double start_s = 0.5;
    double dwell_s = 1.0;
    double distance_mm = 350;
    double distance_jitter_mm = 60;
    double cone_deg = 35;
    double roll_deg = 60;
    std::uint64_t seed = 1;
    std::string board = "marker1";  // or "marker2" on the robot's base (what calibrate marker2 locates)
  } hand_eye_views;
  // The lab's hand-eye calibration file for this rig's camera mount (relative to the scenario), what the workstation
  // uses for the depth path when none is given; empty: none (the depth path then needs one given).
  std::filesystem::path hand_eye_calibration;
};

// A small dark object (a fingertip, an instrument's tip) hiding one sphere of an IR target from the headset: a disc
// facing the headset, gap_mm in front of the sphere on the line to it, from start_s to end_s. Dark in the
// reflectivity and the stereo images, and nearer in the ToF depth.
struct SphereOccluderSpec {
  bool enabled = false;
  std::string target;  // an IR target's name (default: the first)
  int sphere = 0;      // index in its definition
  double radius_mm = 15;
  double gap_mm = 40;
  double start_s = 0;
  double end_s = 1e9;
};

// The rig transforms a real system gets from a factory calibration or a procedure: the simulator publishes each
// (OperatingRoom::publishedCalibration, a recording's metadata) with an error drawn once from these magnitudes, 1
// sigma per axis, seeded; the truth stays in truth.jsonl. Scenario key "calibration_errors"; docs/scenario-format.md
// gives the sources (most are estimates: no vendor publishes them). scale 0: a perfect rig, which states no figures
// (the navigation then assumes the factory's: navigation::factorySigma, the same figures). With factory errors the cube drill against an IR-tracked femur and the
// depth path need the lab's calibrations (calibrate pv, marker2, hand-eye): the shipped scenarios name them.
struct CalibrationErrorSpec {
  double scale = 1;
  // One lab's rig by default: every scenario not naming its own seed has the same headset's and camera's factory
  // errors, so a calibration made on one (calibrate pv, marker2, hand-eye) holds for the others. 0: from the
  // scenario's seed.
  std::uint64_t seed = 1;
  geometry::CalibrationSigma holo_from_tof{1.0, 0.2};          // the headset's ToF sensor (factory)
  geometry::CalibrationSigma holo_from_stereo_left{0.5, 0.1};  // its grey head-tracking cameras (factory)
  geometry::CalibrationSigma holo_from_pv{2.0, 0.25};          // its colour camera (factory; hl2ss users refine it)
  geometry::CalibrationSigma cam_from_cam_rgb{1.5, 0.25};      // the depth camera's colour camera (factory)
  geometry::CalibrationSigma base_from_marker2{1.5, 0.3};      // marker2 on the robot base (a procedure's)
};

struct Scenario {
  std::string name;
  std::uint64_t seed = 1;
  double duration_s = 10;
  std::filesystem::path femur_model;  // default: the shipped right femur
  MotionSpec motion;
  std::vector<IrTargetPlacement> ir_targets;  // default: ir_target_femur on the proximal femur
  TofSpec tof;
  StereoSpec stereo;
  DepthCameraSpec depth_camera;
  DigitizerSpec digitizer;
  ColorCameraSpec color_camera;  // cam_rgb, beside the depth camera
  ColorCameraSpec pv_camera;     // pv, on the headset
  DrillSpec drill;
  std::vector<OccluderSpec> occluders;
  SphereOccluderSpec sphere_occluder;
  MarkerPlacement marker1;
  MarkerPlacement marker2;
  HeadsetSpec headset;
  RobotSpec robot;
  CalibrationErrorSpec calibration_errors;
  // The lab's rig calibration file for this rig (hipnav-rig-calibration, relative to the scenario): what the window
  // and `serve --sim` apply over the published calibration when --rig-calibration is not given; empty: none.
  std::filesystem::path rig_calibration;
  std::vector<std::pair<std::string, Eigen::Vector3d>> fiducials_mm;  // from digitizer.plan, femur frame
  Eigen::Vector3d entry_mm = Eigen::Vector3d::Zero();                  // from drill.plan, femur frame
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
  std::vector<Eigen::Vector3d> touch_points_mm;  // drill.touch_fiducials in the femur frame, from drill.plan
};

// Reads a scenario; paths are relative to the scenario file, `resource_dir` supplies the defaults.
// Throws FileError / FormatError naming the field; unknown fields are warnings (returned).
struct LoadedScenario {
  Scenario scenario;
  std::vector<std::string> warnings;
};
LoadedScenario loadScenario(const std::filesystem::path& file, const std::filesystem::path& resource_dir);
// The defaults alone (what an empty scenario {"version": 1} gives).
Scenario defaultScenario(const std::filesystem::path& resource_dir);

}  // namespace hipnav::sim
