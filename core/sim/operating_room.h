// The simulated operating room: the femur phantom on a hexapod, IR targets, AprilTag markers, the drill, the
// headset (ToF, stereo IR, photo-video camera), the robot-held depth camera with its colour camera, occluders and a
// digitizer, with exact ground truth. Frames depend only on (seed, stream, sequence): the same
// scenario gives the same frames, bit for bit, whatever order or thread they are rendered on.
#pragma once

#include <array>
#include <functional>
#include <map>
#include <memory>
#include <string>

#include "model/mesh.h"
#include "robot/robot_arm.h"
#include "sensors/frames.h"
#include "sim/rasterizer.h"
#include "sim/raycaster.h"
#include "sim/scenario.h"

namespace hipnav::sim {

// Fixed transforms between devices' frames that a real rig would have calibrated once (and the workstation may
// read); everything else in Truth is for evaluation only.
struct RigCalibration {
  geometry::Rigid3 holo_from_tof;
  geometry::Rigid3 holo_from_pv;
  geometry::Rigid3 holo_from_stereo_left;
  geometry::Rigid3 cam_from_cam_rgb;
  geometry::Rigid3 base_from_marker2;  // marker2's mounting on the robot base
  // Of a published calibration: the magnitudes its errors were drawn from, by field name (empty for the truth).
  std::map<std::string, geometry::CalibrationSigma> sigma;
};
// The truth with an error drawn for each transform from `errors` (seeded: the same scenario publishes the same).
RigCalibration publishCalibration(const RigCalibration& truth, const CalibrationErrorSpec& errors, std::uint64_t scenario_seed);

// Ground truth at one instant (world frame, mm).
struct Truth {
  double t_s = 0;
  geometry::Rigid3 world_from_femur;
  geometry::Rigid3 world_from_holo;
  geometry::Rigid3 world_from_anchor;  // the headset's spatial anchor (where the headset was at t = 0)
  geometry::Rigid3 world_from_tof;
  geometry::Rigid3 world_from_pv;
  geometry::Rigid3 world_from_stereo_left;
  geometry::Rigid3 world_from_cam;
  geometry::Rigid3 world_from_cam_rgb;
  geometry::Rigid3 world_from_ee;
  geometry::Rigid3 world_from_base;
  geometry::Rigid3 world_from_marker1;
  geometry::Rigid3 world_from_marker2;
  bool marker1_present = false;
  bool drill_present = false;
  // pivot, spin, moving, touch (preparation); waiting, approach, hold, advance, done ("" without a drill)
  std::string drill_phase;
  std::string drill_touching;  // the fiducial the tip rests on in the touch phase
  geometry::Rigid3 world_from_drill;  // tip at the origin, +z the drilling direction
  geometry::Rigid3 world_from_cube;
  std::map<std::string, geometry::Rigid3> world_from_occluder;  // those in the room now ("hand0", "instrument1")
  bool cone_blocked = false;  // an occluder inside the cone from the depth camera to the femoral head
  bool digitizer_present = false;
  geometry::Rigid3 world_from_digitizer;
  Eigen::Vector3d digitizer_tip_world = Eigen::Vector3d::Zero();  // noise-free
  std::string digitizer_fiducial;  // the fiducial the tip rests on ("" while moving)
  std::map<std::string, geometry::Rigid3> world_from_ir_target;
  int hexapod_move = -1;   // index of the last completed hexapod move (-1 before the first, or no hexapod)
  bool settled = true;     // false while the hexapod is moving
};

class LiveArm;

class OperatingRoom {
 public:
  // Loads the femur model. Throws FileError / FormatError.
  explicit OperatingRoom(Scenario scenario);
  ~OperatingRoom();

  const Scenario& scenario() const { return scenario_; }
  Truth truth(double t_s) const;

  const sensors::TofSensorModel& tofSensor() const { return tof_sensor_; }
  std::shared_ptr<const sensors::UnprojectionMap> tofUnprojection() const { return tof_map_; }
  const sensors::PinholeIntrinsics& stereoIntrinsics() const { return stereo_intrinsics_; }  // each camera's
  const sensors::PinholeIntrinsics& depthIntrinsics() const { return depth_intrinsics_; }
  const sensors::PinholeIntrinsics& colorIntrinsics() const { return color_intrinsics_; }
  const sensors::PinholeIntrinsics& pvIntrinsics() const { return pv_intrinsics_; }
  // The rig's true transforms, for evaluation and rendering; and what the rig has on file (factory calibrations
  // and procedures, with their errors): what a workstation reads.
  const RigCalibration& trueCalibration() const { return calibration_; }
  const RigCalibration& publishedCalibration() const { return published_calibration_; }
  // The femoral head centre in the femur frame (the depth camera's aim and the occlusion cone's end).
  static Eigen::Vector3d femoralHeadInFemur() { return {13.46, 15.86, 85.85}; }

  // Frame `sequence` of each stream, at t = sequence / rate. Different streams may render concurrently (each
  // camera keeps its own buffers; only the ToF moves the raycaster); one stream's frames must render one at a time.
  sensors::TofFrame renderTof(std::uint64_t sequence);
  sensors::DepthFrame renderDepth(std::uint64_t sequence);
  sensors::StereoIrFrame renderStereo(std::uint64_t sequence);
  sensors::DigitizerSample renderDigitizer(std::uint64_t sequence);
  sensors::ColorFrame renderColor(std::uint64_t sequence);  // cam_rgb
  sensors::ColorFrame renderPv(std::uint64_t sequence);     // the headset's photo-video camera
  sensors::RobotState renderRobot(std::uint64_t sequence);
  // The headset's own pose (anchor_from_holo, with its tracking noise) at any instant: what a HoloLens 2 sends with
  // each of its frames (hl2ss mode 1); `sequence` is the frame's, and draws its noise apart from the pose stream's.
  sensors::PoseRecord headsetPoseAt(double t_s, std::uint64_t sequence) const;
  // The headset's own pose (anchor_from_holo) as its inside-out tracking reports it, with jitter.
  sensors::PoseRecord renderHeadset(std::uint64_t sequence);
  // The operator's voice commands (events of type "command") in time order: with a pivot and a spin in the drill's
  // preparation, "pivot" as the pivot starts, "spin" as the spin starts and "calibrated" just before it ends (the
  // drill calibrated in the session); then "touch" while the tip rests on each touch point, at touchTime(i), the
  // middle of its dwell.
  struct VoiceCommand {
    double time_s;
    std::string command;
  };
  std::vector<VoiceCommand> voiceCommands() const;
  sensors::EventRecord renderVoice(std::uint64_t sequence);  // voiceCommands()[sequence]
  double touchTime(std::size_t touch) const;
  // Any renderer as a Frame (for the live source's stream table).
  template <auto Render>
  sensors::Frame renderFrame(std::uint64_t sequence) { return (this->*Render)(sequence); }
  double colorRateHz() const { return scenario_.color_camera.rate_hz; }
  double pvRateHz() const { return scenario_.pv_camera.rate_hz; }
  double robotRateHz() const { return scenario_.robot.rate_hz; }
  double headsetRateHz() const { return scenario_.headset.pose_rate_hz; }
  double digitizerRateHz() const { return scenario_.digitizer.rate_hz; }
  double stereoRateHz() const { return scenario_.stereo.rate_hz; }
  double tableHeightMm() const { return table_height_mm_; }  // world z of the table top
  double tofRateHz() const { return scenario_.tof.rate_hz > 0 ? scenario_.tof.rate_hz : tof_sensor_.rate_hz; }
  double depthRateHz() const { return scenario_.depth_camera.rate_hz; }
  // With robot.arm: the arm's joints at t (radians, 7), the camera following them; empty without the arm.
  std::vector<double> armJoints(double t_s) const;
  // With robot.control "workstation": the arm the workstation commands (nothing otherwise). Asking for the truth or
  // a frame at t steps it to t.
  std::shared_ptr<robot::RobotArm> liveArm() const;

 private:
  struct CameraState;
  struct CameraStateDeleter {
    void operator()(CameraState* state) const;
  };
  // A solid the cameras see: a mesh with its triangles' normals (object frame) and colour.
  struct Solid {
    model::TriangleMesh mesh;
    std::vector<Eigen::Vector3d> normals;
    Eigen::Vector3f albedo;  // linear RGB in [0, 1]
    int raycaster_object = -1;
    int cull = 0;  // closed and outward-facing: +1 (back faces are hidden), inward: -1, open: 0 (draw all)
  };
  struct Tag {
    sensors::ImageU8 texture;
    std::array<Eigen::Vector3d, 4> corners;  // of the whole texture, in its marker's frame
  };
  // One object as a camera sees it in this frame: per triangle, the normal (camera frame, turned to face the
  // camera) and the lit shade.
  struct FrameObject {
    Eigen::Vector3f albedo;
    std::vector<Eigen::Vector3f> normals;
    std::vector<float> shades;
    std::vector<std::array<std::uint8_t, 3>> colors;  // 255 * albedo * shade, rounded
  };

  geometry::Rigid3 worldFromFemur(double t_s, int* move, bool* settled) const;
  geometry::Rigid3 worldFromTof(double t_s) const;
  void drillPose(double t_s, const geometry::Rigid3& world_from_femur, Truth& truth) const;
  void placeOccluders(double t_s, Truth& truth) const;
  // robot.arm: simulates the arm over the whole run (and, with avoid_occlusion, its view planning) once, so frames
  // still depend only on (seed, stream, sequence). Throws InvalidInput when the arm cannot hold the start view.
  void buildArmTrack();
  Solid makeSolid(model::TriangleMesh mesh, const Eigen::Vector3f& albedo, bool seen_by_tof);
  Solid carrier(const model::MarkerDefinition& marker, bool seen_by_tof);  // empty for a bare tag
  std::vector<Tag> makeTags(const model::MarkerDefinition& marker) const;
  static bool blocksCone(const model::TriangleMesh& mesh, const geometry::Rigid3& world_from_object,
                         const Eigen::Vector3d& camera, const Eigen::Vector3d& head);
  // Draws the table, the solids and the tags into `raster` `passes` times at n-rooks sample offsets, calling
  // resolve(pass) after each; objects[id] describes each object id drawn (0: none).
  void rasterizeScene(Rasterizer& raster, const geometry::Rigid3& world_from_camera, const Truth& truth,
                      std::vector<FrameObject>& objects, int passes, const std::function<void(int pass)>& resolve) const;
  void updateRaycaster(const Truth& truth);
  sensors::ColorFrame renderColorCamera(const ColorCameraSpec& spec, CameraState& camera,
                                        const geometry::Rigid3& world_from_camera, const Truth& truth,
                                        std::uint64_t random_stream, std::uint64_t sequence);

  Scenario scenario_;
  Solid femur_;
  Solid drill_;
  Solid cube_body_;
  Solid marker1_body_;
  Solid marker2_body_;
  std::vector<Solid> ir_target_spheres_, ir_target_frames_;  // per target: the spheres, the struts and post
  std::vector<Solid> occluders_;
  std::vector<std::string> occluder_names_;
  std::vector<Tag> cube_tags_, marker1_tags_, marker2_tags_;
  geometry::Rigid3 world_from_femur0_;
  // Where the headset looks, in turn: each gaze held until its end, then turning to the next in headset.turn_s;
  // the last (the site: the IR targets and the entry) held for good.
  struct Gaze {
    double until_s;
    geometry::Rigid3 world_from_tof;
  };
  std::vector<Gaze> gazes_;
  geometry::Rigid3 world_from_cam_;
  geometry::Rigid3 world_from_base_;
  geometry::Rigid3 world_from_marker1_;
  geometry::Rigid3 world_from_marker2_;
  geometry::Rigid3 world_from_digitizer_;
  RigCalibration calibration_;
  RigCalibration published_calibration_;
  sensors::PinholeIntrinsics stereo_intrinsics_;
  sensors::PinholeIntrinsics color_intrinsics_;
  sensors::PinholeIntrinsics pv_intrinsics_;
  Eigen::Vector3d light_world_;  // unit, towards the operating lamp
  std::vector<geometry::Rigid3> parent_from_target_;  // femur_from_target or drill_from_target
  sensors::TofSensorModel tof_sensor_;
  std::shared_ptr<const sensors::UnprojectionMap> tof_map_;
  sensors::PinholeIntrinsics depth_intrinsics_;
  double table_height_mm_ = 0;  // world z of the table top
  Raycaster raycaster_;
  // One per pinhole camera: the rasteriser and image buffers, kept between frames (tens of MB, camera_render.cpp).
  std::unique_ptr<CameraState, CameraStateDeleter> depth_state_, color_state_, pv_state_;
  // The arm's goals for robot.hand_eye_views (none without); throws InvalidInput when the arm cannot reach them.
  std::vector<robot::JointVector> handEyeViewJoints(const robot::ArmModel& model) const;
  struct ArmTrack;  // the simulated arm's joints over the run (robot.arm), operating_room.cpp
  std::shared_ptr<const ArmTrack> arm_track_;
  std::shared_ptr<LiveArm> live_arm_;
};

// A camera pose at `eye` looking at `target` (camera +z forward, +y down in the image, x right), world frame.
geometry::Rigid3 lookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up_hint);

}  // namespace hipnav::sim
