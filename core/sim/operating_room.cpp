// The room's layout, the scripted motions (femur, headset, drill, occluders, digitizer) and the ground truth. The
// sensors are rendered in ir_render.cpp (ToF, stereo IR) and camera_render.cpp (depth, colour).
#include "sim/operating_room.h"
#include "sim/live_arm.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <optional>

#include "base/error.h"
#include "model/primitives.h"
#include "model/ray_triangle.h"
#include "robot/hand_eye.h"
#include "robot/simulated_arm.h"
#include "robot/view_planner.h"
#include "sim/room_math.h"
#include "sim/tag_texture.h"

namespace hipnav::sim {

using detail::easeInOut;
using detail::kPi;
using geometry::Rigid3;

Rigid3 lookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up_hint) {
  const Eigen::Vector3d z = (target - eye).normalized();
  Eigen::Vector3d up = up_hint - up_hint.dot(z) * z;
  if (up.norm() < 1e-9) up = Eigen::Vector3d::UnitX() - z.x() * z;
  const Eigen::Vector3d y = -up.normalized();
  const Eigen::Vector3d x = y.cross(z);
  Eigen::Matrix3d r;
  r << x, y, z;
  return Rigid3(r, eye);
}

namespace {

// A frame whose +z is `facing` and whose +y is as close to `up` as possible (any perpendicular when `up` is
// parallel to `facing`).
Eigen::Matrix3d facingRotation(const Eigen::Vector3d& facing, const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = facing.normalized();
  Eigen::Vector3d y = up - up.dot(z) * z;
  if (y.norm() < 1e-6 * up.norm()) y = z.unitOrthogonal();
  y.normalize();
  Eigen::Matrix3d r;
  r << y.cross(z), y, z;
  return r;
}

}  // namespace

OperatingRoom::Solid OperatingRoom::makeSolid(model::TriangleMesh mesh, const Eigen::Vector3f& albedo, bool seen_by_tof) {
  Solid solid;
  solid.albedo = albedo;
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d n = (mesh.vertices[static_cast<size_t>(t[1])] - mesh.vertices[static_cast<size_t>(t[0])])
                                  .cross(mesh.vertices[static_cast<size_t>(t[2])] - mesh.vertices[static_cast<size_t>(t[0])]);
    solid.normals.push_back(n.norm() > 0 ? Eigen::Vector3d(n.normalized()) : Eigen::Vector3d::UnitZ());
  }
  if (seen_by_tof) solid.raycaster_object = raycaster_.addMesh(mesh);
  const model::MeshInfo info = model::analyzeMesh(mesh);
  if (info.closed()) solid.cull = info.volume_mm3 > 0 ? 1 : -1;
  solid.mesh = std::move(mesh);
  return solid;
}

OperatingRoom::Solid OperatingRoom::carrier(const model::MarkerDefinition& marker, bool seen_by_tof) {
  if (!marker.body_size_mm) return {};  // a bare tag: nothing to draw but the tags
  // 0.05 mm inside the faces, so the tags printed on them are in front.
  return makeSolid(model::makeBox(*marker.body_size_mm - Eigen::Vector3d::Constant(0.1), marker.body_centre_mm),
                   {0.92f, 0.92f, 0.92f}, seen_by_tof);
}

std::vector<OperatingRoom::Tag> OperatingRoom::makeTags(const model::MarkerDefinition& marker) const {
  std::vector<Tag> tags;
  for (const auto& placement : marker.tags) {
    const TagImage image = aprilTagImage(marker.family, placement.id);
    Tag tag;
    tag.texture = image.pixels;
    // size_mm spans the black border's cells; the texture adds the rest of the cells (the white quiet zone).
    const double half = 0.5 * placement.size_mm * image.pixels.width / image.width_at_border;
    const Eigen::Vector3d corners_tag[4] = {{-half, half, 0}, {half, half, 0}, {half, -half, 0}, {-half, -half, 0}};
    for (int i = 0; i < 4; ++i) tag.corners[static_cast<size_t>(i)] = placement.marker_from_tag * corners_tag[i];
    tags.push_back(std::move(tag));
  }
  return tags;
}

OperatingRoom::OperatingRoom(Scenario scenario) : scenario_(std::move(scenario)) {
  const Scenario& s = scenario_;
  femur_ = makeSolid(model::loadMesh(s.femur_model), {0.86f, 0.82f, 0.72f}, true);  // a printed bone phantom
  // The patient lies supine: the femur's anterior (+x) faces the ceiling (world +z), superior (+z) is world +y.
  Eigen::Matrix3d r;
  r << 0, 1, 0, 0, 0, 1, 1, 0, 0;
  world_from_femur0_ = Rigid3(r, Eigen::Vector3d::Zero());
  // With keyframes the first one is the pose at t = 0: the table and the sensors' aim follow it.
  if (s.motion.kind == MotionSpec::Kind::keyframes) world_from_femur0_ = s.motion.keyframes.front().world_from_femur;
  double lowest = INFINITY;
  for (const auto& v : femur_.mesh.vertices) lowest = std::min(lowest, (world_from_femur0_ * v).z());
  table_height_mm_ = lowest - 2.0;
  light_world_ = Eigen::Vector3d(0.2, -0.3, 1.0).normalized();

  // A femur target's plane faces anteriorly (target +z = femur +x), its x along the femur's superior axis; a drill
  // target's faces the drill's -y (up, with the cube), its x along the drill's axis.
  Eigen::Matrix3d femur_target_axes, drill_target_axes;
  femur_target_axes << 0, 0, 1, 0, -1, 0, 1, 0, 0;
  drill_target_axes << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  Eigen::Vector3d target_centre_world = Eigen::Vector3d::Zero();
  int femur_targets = 0;
  for (const auto& placement : s.ir_targets) {
    parent_from_target_.push_back(placement.parent_from_target.value_or(
        Rigid3(placement.on_drill ? drill_target_axes : femur_target_axes, placement.position_mm)));
    if (placement.on_drill) continue;
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (const auto& p : placement.definition.spheres_mm) centroid += p / static_cast<double>(placement.definition.spheres_mm.size());
    target_centre_world += world_from_femur0_ * (parent_from_target_.back() * centroid);
    ++femur_targets;
  }
  // The headset aims at the femur's targets (at the femoral head when there are none).
  if (femur_targets > 0) target_centre_world /= femur_targets;
  else target_centre_world = world_from_femur0_ * femoralHeadInFemur();
  // What the cameras see of each target: the spheres (grey in visible light; the ToF models them analytically),
  // and its frame: a strut from the hub to each sphere and a post into the bone.
  for (const auto& placement : s.ir_targets) {
    const auto& def = placement.definition;
    const double radius = def.sphere_diameter_mm / 2;
    model::TriangleMesh spheres, frame;
    Eigen::Vector3d hub = Eigen::Vector3d::Zero();
    for (const auto& p : def.spheres_mm) hub += p / static_cast<double>(def.spheres_mm.size());
    hub.z() -= radius + 2;
    for (const auto& p : def.spheres_mm) {
      model::appendMesh(spheres, model::makeSphere(radius), Rigid3::translation(p));
      const Eigen::Vector3d base(p.x(), p.y(), hub.z());
      const Eigen::Vector3d strut = base - hub;
      if (strut.norm() > 1)
        model::appendMesh(frame, model::makeCylinder(2.5, 0, strut.norm(), 8),
                          Rigid3(facingRotation(strut, std::abs(strut.normalized().z()) < 0.9 ? Eigen::Vector3d::UnitZ()
                                                                                             : Eigen::Vector3d::UnitX()),
                                 hub));
    }
    model::appendMesh(frame, model::makeCylinder(4, -50, 0, 12), Rigid3::translation(hub));
    ir_target_spheres_.push_back(makeSolid(std::move(spheres), {0.75f, 0.75f, 0.73f}, false));
    ir_target_frames_.push_back(makeSolid(std::move(frame), {0.18f, 0.18f, 0.2f}, true));
  }
  const Eigen::Vector3d head_world = world_from_femur0_ * femoralHeadInFemur();

  // The headset looks down at the target from the front and slightly from the feet. Its sensors sit at fixed
  // offsets from the headset's own frame (holo).
  const Eigen::Vector3d tof_dir = Eigen::Vector3d(0.0, -std::sin(0.35), std::cos(0.35));
  const Eigen::Vector3d eye = target_centre_world + s.tof.distance_mm * tof_dir;
  // The surgeon looks between the IR target and the planned entry, where the drill will work.
  const Eigen::Vector3d gaze =
      s.drill.enabled ? Eigen::Vector3d(0.5 * (target_centre_world + world_from_femur0_ * s.entry_mm)) : target_centre_world;
  const Rigid3 world_from_tof_site = lookAt(eye, gaze, Eigen::Vector3d::UnitY());
  calibration_.holo_from_tof = Rigid3::fromAxisAngle(Eigen::Vector3d(0.05, 0, 0), Eigen::Vector3d(0, -12, 6));
  calibration_.holo_from_pv = Rigid3::fromAxisAngle(Eigen::Vector3d(0.03, 0.01, 0), Eigen::Vector3d(16, -20, 10));
  // The stereo pair: its left camera half a baseline left of the ToF sensor.
  calibration_.holo_from_stereo_left = calibration_.holo_from_tof * Rigid3::translation({-s.stereo.baseline_mm / 2, 0, 0});

  // The robot holds the depth camera above the hip, looking at the femoral head; its colour camera is 25 mm to
  // the side (as on an Xtion Pro Live). The robot's base stands beside the table, towards the head.
  const Eigen::Vector3d cam_dir = Eigen::Vector3d(0.35, 0.25, 1.0).normalized();
  world_from_cam_ = lookAt(head_world + s.depth_camera.distance_mm * cam_dir, head_world, Eigen::Vector3d::UnitY());
  calibration_.cam_from_cam_rgb = Rigid3::translation({25, 0, 0});
  world_from_base_ = Rigid3(Eigen::Quaterniond(Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitZ())),
                            head_world + Eigen::Vector3d(450, 250, -300));
  // marker2 on a bracket of the robot base, turned towards the headset and tilted back 25 degrees (a board seen
  // face-on is the worst case for its pose); marker1 on the table beside the hip. The bracket is the rig's: set
  // once for the floor stand, carried along when the base stands on the cart (a calibration of it holds for both).
  const Eigen::Vector3d bracket = world_from_base_.translation() + Eigen::Vector3d(-150, 0, 320);
  calibration_.base_from_marker2 =
      world_from_base_.inverse() * Rigid3(facingRotation(eye - bracket, Eigen::Vector3d::UnitZ()), bracket) *
      Rigid3::fromAxisAngle(Eigen::Vector3d(25 * kPi / 180, 0, 0));
  // With the simulated arm holding the camera (robot.arm), its base stands on a cart 250 mm higher: from the
  // floor stand above the LBR iiwa 14 reaches the start view only with its elbow nearly straight.
  if (s.robot.arm) world_from_base_ = Rigid3::translation({0, 0, 250}) * world_from_base_;
  world_from_marker2_ = world_from_base_ * calibration_.base_from_marker2;
  const Eigen::Vector3d marker2_position = world_from_marker2_.translation();
  published_calibration_ = publishCalibration(calibration_, s.calibration_errors, s.seed);
  world_from_marker1_ = Rigid3(Eigen::Matrix3d::Identity(),
                               Eigen::Vector3d(head_world.x() - 100, head_world.y() + 100, table_height_mm_ + 3));
  if (s.headset.glance_marker2_s > 0)
    gazes_.push_back({s.headset.glance_marker2_s, lookAt(eye, marker2_position, Eigen::Vector3d::UnitY())});
  if (s.headset.watch_drill_preparation) {
    Truth resting;  // the drill as the preparation begins: the headset watches its marker
    drillPose(s.drill.prepare_s, world_from_femur0_, resting);
    gazes_.push_back({s.drill.preparationEnd_s(), lookAt(eye, resting.world_from_cube.translation(), Eigen::Vector3d::UnitY())});
  }
  gazes_.push_back({INFINITY, world_from_tof_site});

  // The digitizer's base stands on the table beside the femur, turned to face it.
  world_from_digitizer_ = Rigid3(Eigen::Quaterniond(Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitZ())),
                                 Eigen::Vector3d(250, 0, table_height_mm_));
  // The HoloLens 2's pair upright (480 x 640) as hl2ss's client turns it; its values exact in the f32 calibration.
  stereo_intrinsics_ = s.stereo.sensor == "hololens2" ? sensors::PinholeIntrinsics{480, 640, float(s.stereo.focal_px), float(s.stereo.focal_px), 239.5, 319.5, {}}
                                                      : sensors::PinholeIntrinsics{640, 480, s.stereo.focal_px, s.stereo.focal_px, 319.5, 239.5, {}};

  tof_sensor_ = s.tof.sensor == "hololens2" ? sensors::hololens2Ahat() : sensors::hololens1ShortThrow();
  // Modelled as a pinhole with a central valid circle (the real sensor's maps come from the device).
  const double f = s.tof.sensor == "hololens2" ? 220.0 : 190.0;
  sensors::PinholeIntrinsics tof_k{tof_sensor_.width, tof_sensor_.height, f, f, (tof_sensor_.width - 1) / 2.0,
                                   (tof_sensor_.height - 1) / 2.0, {}};
  auto tof_map = sensors::pinholeUnprojectionMap(tof_k, 0.48 * std::min(tof_sensor_.width, tof_sensor_.height));
  if (s.tof.sensor == "hololens2") {
    tof_map.depth_along_ray = true;  // as hl2ss streams the AHAT: the range along each ray
    // The circle as the device's per-pixel calibration states it (devices/hl2ss/ahat.h): the same pixels.
    tof_map.valid_radius_px = sensors::farthestPixelWithin(tof_sensor_.width, tof_sensor_.height, tof_map.valid_radius_px);
  }
  tof_map_ = std::make_shared<sensors::UnprojectionMap>(std::move(tof_map));
  depth_intrinsics_ = {640, 480, 570.3, 570.3, 319.5, 239.5, {}};  // Xtion Pro Live, as OpenNI reports it
  auto centred = [](const ColorCameraSpec& c) {
    return sensors::PinholeIntrinsics{c.width, c.height, c.focal_px, c.focal_px, (c.width - 1) / 2.0, (c.height - 1) / 2.0, {}};
  };
  color_intrinsics_ = centred(s.color_camera);
  pv_intrinsics_ = centred(s.pv_camera);

  // The drill (drill frame: tip at the origin, +z the drilling direction): a 3.2 mm guide wire, the chuck, the
  // body, and the post that carries the cube.
  if (s.drill.enabled) {
    model::TriangleMesh drill = model::makeCylinder(1.6, -80, 0, 12);
    model::appendMesh(drill, model::makeCylinder(8, -95, -80));
    model::appendMesh(drill, model::makeCylinder(22, -250, -95));
    const Rigid3& drill_from_cube = s.drill.drill_from_cube;
    const auto& cube = s.drill.cube;
    const double cube_bottom = cube.body_size_mm ? cube.body_centre_mm.z() - cube.body_size_mm->z() / 2 : 0;
    const Eigen::Vector3d post_end = drill_from_cube * Eigen::Vector3d(0, 0, cube_bottom);  // the cube's bottom face
    const Eigen::Vector3d post_foot(0, 0, post_end.z());
    const Eigen::Vector3d post = post_end - post_foot;
    if (post.norm() > 1) {
      model::appendMesh(drill, model::makeCylinder(4, 0, post.norm(), 8),
                        Rigid3(facingRotation(post, Eigen::Vector3d::UnitZ().cross(post).norm() > 1e-6
                                                        ? Eigen::Vector3d::UnitZ()
                                                        : Eigen::Vector3d::UnitX()),
                               post_foot));
    }
    drill_ = makeSolid(std::move(drill), {0.55f, 0.56f, 0.58f}, true);
    cube_body_ = carrier(cube, true);
    cube_tags_ = makeTags(cube);
  }
  if (s.marker1.enabled) {
    marker1_body_ = carrier(s.marker1.definition, false);
    marker1_tags_ = makeTags(s.marker1.definition);
  }
  if (s.marker2.enabled) {
    marker2_body_ = carrier(s.marker2.definition, false);
    marker2_tags_ = makeTags(s.marker2.definition);
  }
  // Occluders in their own frame: x along the path, z towards the camera. A gloved hand with its forearm coming in
  // from the side, or a retractor-like rod.
  for (size_t i = 0; i < s.occluders.size(); ++i) {
    model::TriangleMesh mesh;
    if (s.occluders[i].kind == "hand") {
      mesh = model::makeBox({85, 100, 28});
      model::appendMesh(mesh, model::makeCylinder(32, 40, 300),
                        Rigid3::fromAxisAngle(Eigen::Vector3d(kPi / 2, 0, 0)));  // the forearm along -y
    } else {
      model::appendMesh(mesh, model::makeCylinder(6, -150, 150, 12), Rigid3::fromAxisAngle(Eigen::Vector3d(kPi / 2, 0, 0)));
    }
    occluders_.push_back(makeSolid(std::move(mesh), s.occluders[i].kind == "hand" ? Eigen::Vector3f(0.52f, 0.42f, 0.74f)
                                                                                    : Eigen::Vector3f(0.65f, 0.66f, 0.68f),
                                   true));
    occluder_names_.push_back(s.occluders[i].kind + std::to_string(i));
  }
  raycaster_.setPose(femur_.raycaster_object, world_from_femur0_);
  if (s.robot.arm) buildArmTrack();
}

OperatingRoom::~OperatingRoom() = default;

struct OperatingRoom::ArmTrack {
  robot::ArmModel model = robot::ArmModel::iiwa14R820();
  double dt_s = 0.005;
  std::vector<robot::JointVector> q;  // at k * dt_s
  robot::JointVector at(double t_s) const {
    const double x = std::max(0.0, t_s / dt_s);
    const size_t k = std::min(static_cast<size_t>(x), q.size() - 1);
    if (k + 1 >= q.size()) return q.back();
    const double f = x - static_cast<double>(k);
    return (1 - f) * q[k] + f * q[k + 1];
  }
};

namespace {

// The hand-eye views (robot.hand_eye_views): each next goal once the arm has held the last for the dwell, the first
// at start_s, after the last the start view again.
class HandEyeViewSchedule {
 public:
  HandEyeViewSchedule(const RobotSpec::HandEyeViews& spec, std::vector<robot::JointVector> goals, const robot::JointVector& home)
      : spec_(spec), goals_(std::move(goals)) {
    if (!goals_.empty()) goals_.push_back(home);
  }
  void update(double t_s, robot::SimulatedArm& arm) {
    if (next_ >= goals_.size() || t_s < spec_.start_s) return;
    const robot::JointState state = arm.state();
    const bool holding = state.mode == robot::ArmMode::holding && state.goal_reached;
    if (!holding) held_since_s_.reset();
    else if (!held_since_s_) held_since_s_ = t_s;
    if (next_ == 0 || (held_since_s_ && t_s - *held_since_s_ >= spec_.dwell_s)) {
      arm.moveToJoints(goals_[next_++]);
      held_since_s_.reset();
    }
  }

 private:
  RobotSpec::HandEyeViews spec_;
  std::vector<robot::JointVector> goals_;
  std::size_t next_ = 0;
  std::optional<double> held_since_s_;
};

}  // namespace

std::vector<robot::JointVector> OperatingRoom::handEyeViewJoints(const robot::ArmModel& model) const {
  const RobotSpec::HandEyeViews& v = scenario_.robot.hand_eye_views;
  if (v.count == 0) return {};
  robot::HandEyeSimulationOptions o;
  o.pairs = v.count;
  o.seed = v.seed;
  o.ee_from_cam = scenario_.robot.ee_from_cam;
  o.base_from_marker = world_from_base_.inverse() * (v.board == "marker2" ? world_from_marker2_ : world_from_marker1_);
  o.distance_mm = v.distance_mm;
  o.distance_jitter_mm = v.distance_jitter_mm;
  o.view_cone_rad = v.cone_deg * kPi / 180;
  o.roll_rad = v.roll_deg * kPi / 180;
  o.marker_noise_mm = o.marker_noise_rad = o.flange_noise_mm = o.flange_noise_rad = 0;  // only the arm's goals
  try {
    return robot::simulateHandEyePairs(model, o).joints_rad;
  } catch (const InvalidInput& e) {
    throw InvalidInput("scenario '" + scenario_.name + "': robot.hand_eye_views: " + e.what());
  }
}

// The arm is simulated once over the run. With avoid_occlusion its controller gets, at every depth frame, the
// vertices of the occluders in the cone to the avoided sphere (the simulator's stand-in for the registration's
// obstacle report, which the workstation computes from the frames), and moves to the view planned.
void OperatingRoom::buildArmTrack() {
  const Scenario& s = scenario_;
  auto track = std::make_shared<ArmTrack>();
  const geometry::Rigid3 base_from_ee0 = world_from_base_.inverse() * world_from_cam_ * s.robot.ee_from_cam.inverse();
  robot::IkOptions ik;
  ik.limit_margin_rad = 10 * kPi / 180;
  robot::JointVector seed;
  seed << 0, 30 * kPi / 180, 0, -60 * kPi / 180, 0, 60 * kPi / 180, 0;
  const robot::IkResult start = robot::solveIk(track->model, base_from_ee0, seed, ik);
  if (!start.converged())
    throw InvalidInput("scenario '" + s.name + "': robot.arm: the arm cannot hold the depth camera at its start view (" +
                       start.message + ")");
  robot::SimulatedArmOptions arm_options;
  arm_options.velocity_scale = s.robot.arm_velocity_scale;
  if (s.robot.workstation_control) {
    live_arm_ = std::make_shared<LiveArm>(track->model, start.q, arm_options, s.robot.pushes, s.robot.ee_from_cam);
    return;
  }
  robot::SimulatedArm arm(track->model, start.q, arm_options);
  HandEyeViewSchedule views(s.robot.hand_eye_views, handEyeViewJoints(track->model), start.q);
  robot::OcclusionAvoidance avoidance(track->model, s.robot.ee_from_cam);
  arm_track_ = track;
  const double femur_radius_mm = s.robot.avoid_femur_radius_mm;
  const double frame_s = 1.0 / s.depth_camera.rate_hz;
  double next_frame_s = 0;
  bool was_guided = false;
  const auto steps = static_cast<size_t>(std::ceil(s.duration_s / track->dt_s)) + 2;
  for (size_t k = 0; k < steps; ++k) {
    const double t = static_cast<double>(k) * track->dt_s;
    track->q.push_back(arm.state().position_rad);
    // The scenario's pushes (hand guiding): compliant while one acts and settles, then holding.
    if (!s.robot.pushes.empty()) {
      const bool want = pushCompliant(s.robot.pushes, t);
      if (want != arm.compliant()) arm.setCompliant(want);
      if (!want && was_guided) avoidance.resetWorkingView();  // the surgeon chose a new working view
      was_guided = want;
      arm.setExternalWrench(pushWrench(s.robot.pushes, t, (track->model.forward(arm.state().position_rad) * s.robot.ee_from_cam).rotationMatrix()));
    }
    if (s.robot.avoid_occlusion && t + 1e-9 >= next_frame_s && !was_guided) {  // nothing commanded while guided
      next_frame_s += frame_s;
      const Truth now = truth(t);
      const Eigen::Vector3d camera = now.world_from_cam.translation();
      const Eigen::Vector3d head = now.world_from_femur * femoralHeadInFemur();
      const Eigen::Vector3d head_in_base = world_from_base_.inverse() * head;
      const Eigen::Vector3d camera_in_base = world_from_base_.inverse() * camera;
      std::vector<robot::ObstacleSphere> points;
      for (size_t i = 0; i < occluders_.size(); ++i) {
        const auto it = now.world_from_occluder.find(occluder_names_[i]);
        if (it == now.world_from_occluder.end()) continue;
        // Points over the occluder's surface, at most 20 mm apart (its vertices alone miss a face across the cone).
        std::vector<robot::ObstacleSphere> vertices;
        const Rigid3 base_from_object = world_from_base_.inverse() * it->second;
        const model::TriangleMesh& mesh = occluders_[i].mesh;
        for (const auto& tri : mesh.triangles) {
          const Eigen::Vector3d& a = mesh.vertices[static_cast<size_t>(tri[0])];
          const Eigen::Vector3d& b = mesh.vertices[static_cast<size_t>(tri[1])];
          const Eigen::Vector3d& c = mesh.vertices[static_cast<size_t>(tri[2])];
          const double longest = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
          const int n = std::max(1, static_cast<int>(std::ceil(longest / 20.0)));
          for (int u = 0; u <= n; ++u)
            for (int v = 0; u + v <= n; ++v)
              vertices.push_back({base_from_object * (a + (b - a) * u / n + (c - a) * v / n), 0.0});
        }
        if (!robot::coneIsFree(camera_in_base, head_in_base, femur_radius_mm, vertices, 0.0))
          points.insert(points.end(), vertices.begin(), vertices.end());
      }
      const auto decision = avoidance.update(points, arm.state().position_rad, head_in_base, femur_radius_mm);
      if (decision.action == robot::OcclusionAvoidance::Action::new_plan) arm.moveToJoints(decision.plan.q_rad);
      if (decision.action == robot::OcclusionAvoidance::Action::no_reachable_view) arm.stop();
    }
    views.update(t, arm);
    arm.step(track->dt_s);
  }
}

std::shared_ptr<robot::RobotArm> OperatingRoom::liveArm() const { return live_arm_; }

std::vector<double> OperatingRoom::armJoints(double t_s) const {
  if (!arm_track_ && !live_arm_) return {};
  const robot::JointVector q = live_arm_ ? live_arm_->jointsAt(t_s) : arm_track_->at(t_s);
  return {q.data(), q.data() + q.size()};
}

Rigid3 OperatingRoom::worldFromFemur(double t, int* move, bool* settled) const {
  const MotionSpec& m = scenario_.motion;
  *move = -1;
  *settled = true;
  switch (m.kind) {
    case MotionSpec::Kind::static_pose: return world_from_femur0_;
    case MotionSpec::Kind::gentle: {
      *settled = false;  // always moving
      const double w = 2 * kPi / m.period_s;
      const Eigen::Vector3d offset = m.amplitude_mm * Eigen::Vector3d(std::sin(w * t), 0.6 * std::sin(0.7 * w * t + 1.0),
                                                                      0.3 * std::sin(1.3 * w * t + 2.0));
      const Rigid3 sway = Rigid3::fromAxisAngle(Eigen::Vector3d(0.01 * std::sin(0.5 * w * t), 0, 0), offset);
      return sway * world_from_femur0_;
    }
    case MotionSpec::Kind::hexapod_translations: {
      // Blocks along x, y, z and the diagonal; each block starts from the origin. Timeline: dwell, then per move
      // (move_s of motion, dwell_s still).
      const int n = m.moves_per_axis;
      const Eigen::Vector3d axes[4] = {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ(),
                                       Eigen::Vector3d(1, 1, 1)};
      auto position = [&](int k) -> Eigen::Vector3d {  // position after move k (k = -1: origin)
        if (k < 0) return Eigen::Vector3d::Zero();
        const int block = k / (n + 1), step = k % (n + 1);  // step n returns to the origin
        return step == n ? Eigen::Vector3d::Zero() : Eigen::Vector3d(axes[block] * m.step_mm * (step + 1));
      };
      const int total_moves = 4 * (n + 1);  // every block ends by returning to the origin
      const double period = m.move_s + m.dwell_s;
      if (t < m.dwell_s) return world_from_femur0_;
      const int k = std::min(static_cast<int>((t - m.dwell_s) / period), total_moves);
      if (k >= total_moves) {
        *move = total_moves - 1;
        return Rigid3::translation(position(total_moves - 1)) * world_from_femur0_;
      }
      const double phase = t - m.dwell_s - k * period;
      const double s = easeInOut(phase / m.move_s);
      *settled = phase >= m.move_s;
      *move = *settled ? k : k - 1;
      const Eigen::Vector3d p = position(k - 1) + s * (position(k) - position(k - 1));
      return Rigid3::translation(p) * world_from_femur0_;
    }
    case MotionSpec::Kind::keyframes: {
      const auto& k = m.keyframes;
      if (t <= k.front().t_s) return k.front().world_from_femur;
      if (t >= k.back().t_s) return k.back().world_from_femur;
      const auto next = std::upper_bound(k.begin(), k.end(), t, [](double v, const Keyframe& f) { return v < f.t_s; });
      const auto prev = next - 1;
      *settled = false;
      return geometry::interpolate(prev->world_from_femur, next->world_from_femur,
                                   (t - prev->t_s) / (next->t_s - prev->t_s));
    }
  }
  return world_from_femur0_;
}

Rigid3 OperatingRoom::worldFromTof(double t) const {
  const double turn_s = scenario_.headset.turn_s;
  for (size_t i = 0; i < gazes_.size(); ++i) {
    if (t <= gazes_[i].until_s) {
      const double since = i == 0 ? INFINITY : t - gazes_[i - 1].until_s;  // into the turn from the previous gaze
      if (since >= turn_s) return gazes_[i].world_from_tof;
      return geometry::interpolate(gazes_[i - 1].world_from_tof, gazes_[i].world_from_tof, easeInOut(since / turn_s));
    }
  }
  return gazes_.back().world_from_tof;
}

// The drill script in the femur frame, around the planned axis (entry, direction) with u, v perpendicular to it.
void OperatingRoom::drillPose(double t, const Rigid3& world_from_femur, Truth& truth) const {
  const DrillSpec& d = scenario_.drill;
  if (!d.enabled) return;
  truth.drill_present = true;
  const Eigen::Vector3d& entry = scenario_.entry_mm;
  const Eigen::Vector3d dir = scenario_.direction.normalized();
  // The femur's anterior (+x) is up for a supine patient: the cube rides above the drill (for a plan drilling
  // straight down, on the superior side).
  const Eigen::Vector3d anterior = std::abs(dir.x()) < 0.95 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d u = (anterior - anterior.dot(dir) * dir).normalized();
  const Eigen::Vector3d v = dir.cross(u);
  auto pose = [&](double back_mm, double offset_mm, double angle_deg, const Eigen::Vector3d& offset_dir) {
    const Eigen::Vector3d axis = Eigen::AngleAxisd(angle_deg * kPi / 180, v) * dir;
    const Eigen::Vector3d tip = entry - back_mm * dir + offset_mm * offset_dir;
    // Drill -y (towards the cube) as close to anterior as the axis allows.
    return Rigid3(facingRotation(axis, -anterior), tip);
  };
  const Rigid3 start = pose(d.start_distance_mm, d.start_offset_mm, d.start_angle_deg, (u + v).normalized());
  const Rigid3 aligned = pose(0, d.final_offset_mm, d.final_angle_deg, v);
  const double t_aligned = d.start_s + d.approach_s, t_advance = t_aligned + d.hold_s;
  Rigid3 femur_from_drill;
  std::optional<Rigid3> world_from_drill;  // the pivot and the spin happen in a divot fixed in the room
  if (t >= d.prepare_s && t < d.preparationEnd_s()) {
    const Rigid3 divot = world_from_femur0_ * start;  // the start pose, the tip in the divot
    double local = t - d.prepare_s;
    if (local < d.pivot_s) {
      // The axis circles a cone twice, its tilt easing in and out so the motion starts and ends at rest.
      const double s = local / d.pivot_s;
      const double tilt = d.pivot_deg * kPi / 180 * easeInOut(std::min(1.0, std::min(s, 1 - s) / 0.15));
      const double azimuth = 4 * kPi * s;
      world_from_drill = divot * Rigid3::fromAxisAngle(tilt * Eigen::Vector3d(std::cos(azimuth), std::sin(azimuth), 0));
      truth.drill_phase = "pivot";
    } else if ((local -= d.pivot_s) < d.spin_s) {
      const double angle = d.spin_deg * kPi / 180 * std::sin(2 * kPi * local / d.spin_s);
      world_from_drill = divot * Rigid3::fromAxisAngle(angle * Eigen::Vector3d::UnitZ());
      truth.drill_phase = "spin";
    } else {
      // Touching fiducials from the anterior side, the axis halfway between posterior and the planned direction:
      // move to each, rest on it, and finally back to the start pose.
      local -= d.spin_s;
      const Eigen::Matrix3d touch_rotation = facingRotation((dir - anterior).normalized(), -anterior);
      const auto& points = scenario_.touch_points_mm;
      const double period = d.touch_dwell_s + d.touch_move_s;
      const auto i = static_cast<size_t>(local / period);
      const double phase = local - static_cast<double>(i) * period;
      const Rigid3 from = i == 0 ? start : Rigid3(touch_rotation, points[i - 1]);
      const Rigid3 to = i < points.size() ? Rigid3(touch_rotation, points[i]) : start;
      if (phase < d.touch_move_s || i >= points.size()) {
        femur_from_drill = geometry::interpolate(from, to, easeInOut(std::min(1.0, phase / d.touch_move_s)));
        truth.drill_phase = "moving";
      } else {
        femur_from_drill = to;
        truth.drill_phase = "touch";
        truth.drill_touching = d.touch_fiducials[i];
      }
    }
  } else if (t < d.start_s) {
    femur_from_drill = start;
    truth.drill_phase = "waiting";
  } else if (t < t_aligned) {
    femur_from_drill = geometry::interpolate(start, aligned, easeInOut((t - d.start_s) / d.approach_s));
    truth.drill_phase = "approach";
  } else if (t < t_advance) {
    femur_from_drill = aligned;
    truth.drill_phase = "hold";
  } else {
    const double s = d.advance_mm > 0 ? std::clamp((t - t_advance) / d.advance_s, 0.0, 1.0) : 1.0;
    femur_from_drill = aligned * Rigid3::translation({0, 0, s * d.advance_mm});
    truth.drill_phase = s < 1 ? "advance" : "done";
  }
  // Physiological tremor (8-12 Hz, a few tenths of a mm for a supported hand), smooth and seeded.
  detail::SimRandom rng = detail::frameRng(scenario_.seed, detail::kDrillRandom, 0);
  double p[6];
  for (double& x : p) x = 2 * kPi * rng.uniform();
  const double w1 = 2 * kPi * 8.3, w2 = 2 * kPi * 10.7;
  const Eigen::Vector3d shake = d.tremor_mm * Eigen::Vector3d(std::sin(w1 * t + p[0]), std::sin(w2 * t + p[1]),
                                                              0.5 * std::sin(w1 * t + p[2]));
  const Eigen::Vector3d tilt = d.tremor_deg * kPi / 180 *
                               Eigen::Vector3d(std::sin(w2 * t + p[3]), std::sin(w1 * t + p[4]), 0.3 * std::sin(w2 * t + p[5]));
  const Rigid3 held = world_from_drill ? *world_from_drill : world_from_femur * femur_from_drill;
  // In the divot only the hand's tilt shakes the drill, the tip stays put.
  const Eigen::Vector3d tip_shake = world_from_drill ? Eigen::Vector3d::Zero() : world_from_femur.rotate(shake);
  truth.world_from_drill = Rigid3::translation(tip_shake) * held * Rigid3::fromAxisAngle(tilt);
  truth.world_from_cube = truth.world_from_drill * d.drill_from_cube;
}

void OperatingRoom::placeOccluders(double t, Truth& truth) const {
  const Eigen::Vector3d camera = world_from_cam_.translation();
  const Eigen::Vector3d head = truth.world_from_femur * femoralHeadInFemur();
  const Eigen::Vector3d along = world_from_cam_.rotation().toRotationMatrix().col(0);
  for (size_t i = 0; i < scenario_.occluders.size(); ++i) {
    // In the room from start_s to start_s + duration_s, crossing the cone at mid-time.
    const OccluderSpec& o = scenario_.occluders[i];
    if (t < o.start_s || t > o.start_s + o.duration_s + o.hold_s) continue;
    // In for half its crossing, held, out for the other half.
    const double moving_s = t - o.start_s < o.duration_s / 2 ? t - o.start_s : std::max(o.duration_s / 2, t - o.start_s - o.hold_s);
    const double s = moving_s / o.duration_s - 0.5;
    const Eigen::Vector3d centre = head + o.position * (camera - head) + s * o.travel_mm * along;
    const Eigen::Vector3d z = (camera - head).normalized();
    const Rigid3 pose(facingRotation(z, z.cross(along)), centre);  // x along the path, z towards the camera
    truth.world_from_occluder[occluder_names_[i]] = pose;
    // The cone from where the camera is now (the occluders' paths cross the start view's cone).
    if (!truth.cone_blocked) truth.cone_blocked = blocksCone(occluders_[i].mesh, pose, truth.world_from_cam.translation(), head);
  }
}

// Whether a solid enters the cone from `camera` to a 50 mm sphere around `head` (the registration's region of
// interest): rays from the camera to the axis and four rings of the sphere's disk, against its triangles
// (Moller-Trumbore), up to the disk.
bool OperatingRoom::blocksCone(const model::TriangleMesh& mesh, const Rigid3& world_from_object, const Eigen::Vector3d& camera,
                               const Eigen::Vector3d& head) {
  const Rigid3 object_from_world = world_from_object.inverse();
  const Eigen::Vector3d origin = object_from_world * camera;
  const Eigen::Vector3d axis = head - camera;
  const Eigen::Vector3d e1 = axis.unitOrthogonal(), e2 = axis.normalized().cross(e1);
  auto hits = [&](const Eigen::Vector3d& end_world) {
    const Eigen::Vector3d d = object_from_world.rotate(end_world - camera);  // t in (0, 1) up to the disk
    for (const auto& tri : mesh.triangles) {
      const auto t = model::rayTriangle(origin, d, mesh.vertices[static_cast<size_t>(tri[0])],
                                        mesh.vertices[static_cast<size_t>(tri[1])], mesh.vertices[static_cast<size_t>(tri[2])]);
      if (t && *t > 0 && *t < 1) return true;
    }
    return false;
  };
  if (hits(head)) return true;
  for (int ring = 1; ring <= 4; ++ring)
    for (int k = 0; k < 24; ++k) {
      const double a = 2 * kPi * (k + 0.5 * ring) / 24;
      if (hits(head + 12.5 * ring * (std::cos(a) * e1 + std::sin(a) * e2))) return true;
    }
  return false;
}

Truth OperatingRoom::truth(double t_s) const {
  Truth truth;
  truth.t_s = t_s;
  truth.world_from_femur = worldFromFemur(t_s, &truth.hexapod_move, &truth.settled);
  truth.world_from_tof = worldFromTof(t_s);
  truth.world_from_holo = truth.world_from_tof * calibration_.holo_from_tof.inverse();
  truth.world_from_anchor = worldFromTof(0) * calibration_.holo_from_tof.inverse();
  truth.world_from_pv = truth.world_from_holo * calibration_.holo_from_pv;
  truth.world_from_stereo_left = truth.world_from_holo * calibration_.holo_from_stereo_left;
  if (live_arm_) {
    truth.world_from_ee = world_from_base_ * live_arm_->model().forward(live_arm_->jointsAt(t_s));
    truth.world_from_cam = truth.world_from_ee * scenario_.robot.ee_from_cam;
  } else if (arm_track_) {
    truth.world_from_ee = world_from_base_ * arm_track_->model.forward(arm_track_->at(t_s));
    truth.world_from_cam = truth.world_from_ee * scenario_.robot.ee_from_cam;
  } else {
    truth.world_from_cam = world_from_cam_;
    truth.world_from_ee = world_from_cam_ * scenario_.robot.ee_from_cam.inverse();
  }
  truth.world_from_cam_rgb = truth.world_from_cam * calibration_.cam_from_cam_rgb;
  truth.world_from_base = world_from_base_;
  truth.world_from_marker1 = world_from_marker1_;
  truth.world_from_marker2 = world_from_marker2_;
  truth.marker1_present = scenario_.marker1.enabled && (scenario_.marker1.removed_s < 0 || t_s < scenario_.marker1.removed_s);
  truth.world_from_digitizer = world_from_digitizer_;
  truth.digitizer_present = scenario_.digitizer.enabled && !scenario_.fiducials_mm.empty();
  drillPose(t_s, truth.world_from_femur, truth);
  placeOccluders(t_s, truth);
  // The digitizer script: rest on fiducial i for dwell_s, then move to the next one in move_s.
  const DigitizerSpec& d = scenario_.digitizer;
  const auto& fiducials = scenario_.fiducials_mm;
  if (d.enabled && !fiducials.empty()) {
    const double period = d.dwell_s + d.move_s;
    const double local = std::max(0.0, t_s - d.start_s);
    const auto i = std::min(static_cast<size_t>(local / period), fiducials.size() - 1);
    const double phase = local - static_cast<double>(i) * period;
    const Eigen::Vector3d here = truth.world_from_femur * fiducials[i].second;
    if (phase <= d.dwell_s || i + 1 == fiducials.size()) {
      truth.digitizer_tip_world = here;
      truth.digitizer_fiducial = t_s >= d.start_s ? fiducials[i].first : "";
    } else {
      const Eigen::Vector3d next = truth.world_from_femur * fiducials[i + 1].second;
      truth.digitizer_tip_world = here + easeInOut((phase - d.dwell_s) / d.move_s) * (next - here);
    }
  }
  for (size_t i = 0; i < scenario_.ir_targets.size(); ++i)
    truth.world_from_ir_target[scenario_.ir_targets[i].definition.name] =
        (scenario_.ir_targets[i].on_drill ? truth.world_from_drill : truth.world_from_femur) * parent_from_target_[i];
  return truth;
}

void OperatingRoom::updateRaycaster(const Truth& truth) {
  raycaster_.setPose(femur_.raycaster_object, truth.world_from_femur);
  for (size_t i = 0; i < ir_target_frames_.size(); ++i)
    raycaster_.setPose(ir_target_frames_[i].raycaster_object,
                       truth.world_from_ir_target.at(scenario_.ir_targets[i].definition.name));
  if (drill_.raycaster_object >= 0) raycaster_.setPose(drill_.raycaster_object, truth.world_from_drill);
  if (cube_body_.raycaster_object >= 0) raycaster_.setPose(cube_body_.raycaster_object, truth.world_from_cube);
  for (size_t i = 0; i < occluders_.size(); ++i) {
    const auto it = truth.world_from_occluder.find(occluder_names_[i]);
    raycaster_.setVisible(occluders_[i].raycaster_object, it != truth.world_from_occluder.end());
    if (it != truth.world_from_occluder.end()) raycaster_.setPose(occluders_[i].raycaster_object, it->second);
  }
}

sensors::DigitizerSample OperatingRoom::renderDigitizer(std::uint64_t sequence) {
  const DigitizerSpec& d = scenario_.digitizer;
  const double t = static_cast<double>(sequence) / d.rate_hz;
  const Truth state = truth(t);
  detail::SimRandom rng = detail::frameRng(scenario_.seed, detail::kDigitizerRandom, sequence);
  const double sigma = d.noise_mm / std::sqrt(3.0);  // 3-D RMS = noise_mm
  sensors::DigitizerSample sample;
  sample.header = {sequence, static_cast<std::int64_t>(t * 1e9), static_cast<std::int64_t>(t * 1e9)};
  sample.tip_mm = world_from_digitizer_.inverse() * state.digitizer_tip_world +
                  sigma * Eigen::Vector3d(rng.gauss(), rng.gauss(), rng.gauss());
  // The operator presses once per fiducial, halfway through the dwell.
  if (!state.digitizer_fiducial.empty()) {
    const double phase = std::fmod(t - d.start_s, d.dwell_s + d.move_s);
    sample.button = std::abs(phase - d.dwell_s / 2) < 0.5 / d.rate_hz;
  }
  return sample;
}

sensors::RobotState OperatingRoom::renderRobot(std::uint64_t sequence) {
  const double t = static_cast<double>(sequence) / scenario_.robot.rate_hz;
  const Truth state = truth(t);
  sensors::RobotState robot;
  robot.header = {sequence, static_cast<std::int64_t>(t * 1e9), static_cast<std::int64_t>(t * 1e9)};
  // The flange pose as the controller reports it (its forward kinematics is exact to well under our noise).
  // Joint angles with the simulated arm (robot.arm); without it the list is empty.
  robot.base_from_ee = state.world_from_base.inverse() * state.world_from_ee;
  robot.joint_positions_rad = armJoints(t);
  return robot;
}

double OperatingRoom::touchTime(std::size_t touch) const {
  const DrillSpec& d = scenario_.drill;
  return d.prepare_s + d.pivot_s + d.spin_s + static_cast<double>(touch) * (d.touch_dwell_s + d.touch_move_s) +
         d.touch_move_s + 0.5 * d.touch_dwell_s;
}

std::vector<OperatingRoom::VoiceCommand> OperatingRoom::voiceCommands() const {
  const DrillSpec& d = scenario_.drill;
  std::vector<VoiceCommand> commands;
  if (d.enabled && d.pivot_s > 0 && d.spin_s > 0) {
    const double spin_at = d.prepare_s + d.pivot_s;
    commands.push_back({d.prepare_s, "pivot"});
    commands.push_back({spin_at, "spin"});
    commands.push_back({spin_at + d.spin_s - std::min(0.1, 0.05 * d.spin_s), "calibrated"});  // still in the divot
  }
  for (std::size_t i = 0; i < scenario_.touch_points_mm.size(); ++i) commands.push_back({touchTime(i), "touch"});
  return commands;
}

sensors::EventRecord OperatingRoom::renderVoice(std::uint64_t sequence) {
  const std::vector<VoiceCommand> commands = voiceCommands();
  if (sequence >= commands.size()) throw InvalidInput("the simulator's operator says " + std::to_string(commands.size()) + " commands");
  const VoiceCommand& command = commands[sequence];
  sensors::EventRecord event;
  event.header = {sequence, static_cast<std::int64_t>(command.time_s * 1e9), static_cast<std::int64_t>(command.time_s * 1e9)};
  event.type = "command";
  event.json = nlohmann::json{{"command", command.command}, {"source", "voice"}}.dump();
  return event;
}

namespace {

sensors::PoseRecord noisyHeadsetPose(const HeadsetSpec& h, const Truth& state, double t, std::uint64_t sequence, detail::SimRandom rng) {
  const double sigma_mm = h.pose_noise_mm / std::sqrt(3.0), sigma_rad = h.pose_noise_deg * kPi / 180 / std::sqrt(3.0);
  const Eigen::Vector3d dt(rng.gauss(), rng.gauss(), rng.gauss()), dr(rng.gauss(), rng.gauss(), rng.gauss());
  sensors::PoseRecord pose;
  pose.header = {sequence, static_cast<std::int64_t>(t * 1e9), static_cast<std::int64_t>(t * 1e9)};
  pose.dst = "anchor";
  pose.src = "holo";
  pose.dst_from_src = Rigid3::translation(sigma_mm * dt) * state.world_from_anchor.inverse() * state.world_from_holo *
                      Rigid3::fromAxisAngle(sigma_rad * dr);
  pose.status = "ok";
  return pose;
}

}  // namespace

sensors::PoseRecord OperatingRoom::renderHeadset(std::uint64_t sequence) {
  const double t = static_cast<double>(sequence) / scenario_.headset.pose_rate_hz;
  return noisyHeadsetPose(scenario_.headset, truth(t), t, sequence, detail::frameRng(scenario_.seed, detail::kHeadsetRandom, sequence));
}

sensors::PoseRecord OperatingRoom::headsetPoseAt(double t_s, std::uint64_t sequence) const {
  return noisyHeadsetPose(scenario_.headset, truth(t_s), t_s, sequence, detail::frameRng(scenario_.seed, detail::kFramePoseRandom, sequence));
}

}  // namespace hipnav::sim
