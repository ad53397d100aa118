// Scenario JSON reading with defaults and field-named errors.
#include "sim/scenario.h"

#include <algorithm>
#include <cmath>

#include "base/error.h"
#include "base/json_reader.h"
#include "geometry/pose_json.h"
#include "plan/plan.h"

namespace hipnav::sim {
namespace {

std::filesystem::path resolve(const std::string& text, const std::filesystem::path& base) {
  std::filesystem::path p(text);
  return (p.is_relative() ? base / p : p).lexically_normal();
}

void collect(const JsonObjectReader& r, std::vector<std::string>& warnings) {
  for (const auto& key : r.unreadKeys()) warnings.push_back(r.file() + ": " + key + ": unknown field (ignored)");
}

constexpr double kPi = 3.14159265358979323846;

double positive(const JsonObjectReader& r, const char* key, double fallback, double max) {
  const double v = r.number(key, fallback);
  if (!(v > 0) || v > max) r.fail(key, "must be in (0, " + std::to_string(max) + "]");
  return v;
}

double inRange(const JsonObjectReader& r, const char* key, double fallback, double min, double max) {
  const double v = r.number(key, fallback);
  if (v < min || v > max) r.fail(key, "must be in [" + std::to_string(min) + ", " + std::to_string(max) + "]");
  return v;
}

int wholeNumber(const JsonObjectReader& r, const char* key, int fallback, int min, int max) {
  const double v = r.number(key, fallback);
  if (v < min || v > max || v != std::floor(v))
    r.fail(key, "must be a whole number in [" + std::to_string(min) + ", " + std::to_string(max) + "]");
  return static_cast<int>(v);
}

void readColorCamera(const JsonObjectReader& r, ColorCameraSpec& c) {
  c.enabled = r.boolean("enabled", c.enabled);
  c.width = wholeNumber(r, "width", c.width, 16, 4096);
  c.height = wholeNumber(r, "height", c.height, 16, 4096);
  c.focal_px = positive(r, "focal_px", c.focal_px, 20000);
  c.rate_hz = positive(r, "rate_hz", c.rate_hz, 240);
  c.samples_per_pixel = wholeNumber(r, "samples_per_pixel", c.samples_per_pixel, 1, 16);
  c.blur_px = inRange(r, "blur_px", c.blur_px, 0, 20);
  c.noise = inRange(r, "noise", c.noise, 0, 100);
}

MarkerPlacement readMarker(const JsonObjectReader& r, MarkerPlacement m, const std::filesystem::path& base) {
  m.enabled = r.boolean("enabled", m.enabled);
  if (r.has("definition")) {
    m.definition_file = resolve(r.string("definition"), base);
    try {
      m.definition = model::loadMarker(m.definition_file);
    } catch (const Error& e) {
      r.fail("definition", e.what());
    }
  }
  m.removed_s = r.number("removed_s", m.removed_s);
  return m;
}

std::vector<std::pair<std::string, Eigen::Vector3d>> planFiducials(const plan::Plan& p) {
  std::vector<std::pair<std::string, Eigen::Vector3d>> list;
  for (const auto& f : p.fiducials) list.emplace_back(f.name, f.position_mm);
  return list;
}

// The top-level fields: name, seed and duration_s.
void readRun(const JsonObjectReader& root, const std::filesystem::path& file, Scenario& s) {
  s.name = root.string("name", file.stem().string());
  if (root.has("seed")) {
    const double seed = root.number("seed");
    if (seed < 0 || seed != std::floor(seed) || seed > 9.007e15) root.fail("seed", "must be a whole number >= 0");
    s.seed = static_cast<std::uint64_t>(seed);
  }
  s.duration_s = positive(root, "duration_s", s.duration_s, 3600);
}

void readFemur(const JsonObjectReader& root, const std::filesystem::path& base, Scenario& s,
               std::vector<std::string>& warnings) {
  if (auto femur = root.optionalObject("femur")) {
    if (femur->has("model")) s.femur_model = resolve(femur->string("model"), base);
    collect(*femur, warnings);
  }
}

// The femur's motion, and the hexapod schedule's own duration unless the file gives one.
void readMotion(const JsonObjectReader& root, Scenario& s, std::vector<std::string>& warnings) {
  const std::string& name = root.file();  // the file that the nested readers' errors name
  if (auto motion = root.optionalObject("motion")) {
    MotionSpec& m = s.motion;
    if (motion->has("keyframes")) {
      m.kind = MotionSpec::Kind::keyframes;
      const nlohmann::json& frames = motion->array("keyframes");
      if (frames.empty()) motion->fail("keyframes", "needs at least one keyframe");
      for (size_t i = 0; i < frames.size(); ++i) {
        const JsonObjectReader k(frames[i], name, motion->fieldPath("keyframes") + "[" + std::to_string(i) + "]");
        Keyframe frame;
        frame.t_s = k.number("t_s");
        frame.world_from_femur = geometry::readRowMajorPose(k.array("world_from_femur"), name, k.fieldPath("world_from_femur"));
        if (!m.keyframes.empty() && frame.t_s <= m.keyframes.back().t_s) k.fail("t_s", "keyframe times must increase");
        m.keyframes.push_back(frame);
        collect(k, warnings);
      }
    } else {
      const std::string preset = motion->string("preset", "static");
      if (preset == "static") m.kind = MotionSpec::Kind::static_pose;
      else if (preset == "gentle") m.kind = MotionSpec::Kind::gentle;
      else if (preset == "hexapod-translations") m.kind = MotionSpec::Kind::hexapod_translations;
      else motion->fail("preset", "unknown preset '" + preset + "' (static, gentle, hexapod-translations)");
    }
    m.amplitude_mm = positive(*motion, "amplitude_mm", m.amplitude_mm, 100);
    m.period_s = positive(*motion, "period_s", m.period_s, 600);
    m.step_mm = positive(*motion, "step_mm", m.step_mm, 50);
    const double moves = motion->number("moves_per_axis", m.moves_per_axis);
    if (moves < 1 || moves > 100 || moves != std::floor(moves)) motion->fail("moves_per_axis", "must be a whole number in [1, 100]");
    m.moves_per_axis = static_cast<int>(moves);
    m.dwell_s = positive(*motion, "dwell_s", m.dwell_s, 60);
    m.move_s = positive(*motion, "move_s", m.move_s, 60);
    collect(*motion, warnings);
  }
  if (s.motion.kind == MotionSpec::Kind::hexapod_translations && !root.has("duration_s"))
    s.duration_s = std::min(3600.0, s.motion.dwell_s + 4 * (s.motion.moves_per_axis + 1) * (s.motion.move_s + s.motion.dwell_s));
}

void readIrTargets(const JsonObjectReader& root, const std::filesystem::path& base, Scenario& s,
                  std::vector<std::string>& warnings) {
  const std::string& name = root.file();  // the file that the nested readers' errors name
  if (root.has("ir_targets")) {
    s.ir_targets.clear();
    const nlohmann::json& targets = root.array("ir_targets");
    if (targets.size() > 16) root.fail("ir_targets", "at most 16 targets");
    for (size_t i = 0; i < targets.size(); ++i) {
      const JsonObjectReader t(targets[i], name, "ir_targets[" + std::to_string(i) + "]");
      IrTargetPlacement placement;
      placement.definition_file = resolve(t.string("definition"), base);
      try {
        placement.definition = model::loadIrTarget(placement.definition_file);
      } catch (const Error& e) {
        t.fail("definition", e.what());
      }
      const std::string parent = t.string("attached_to", "femur");
      if (parent != "femur" && parent != "drill") t.fail("attached_to", "use femur or drill");
      placement.on_drill = parent == "drill";
      // position_in_femur_mm: the name of version 1's first release, still read for femur targets.
      if (t.has("parent_from_target")) {
        if (t.has("position_mm")) t.fail("parent_from_target", "give either position_mm or parent_from_target");
        placement.parent_from_target = geometry::readRowMajorPose(t.array("parent_from_target"), name, t.fieldPath("parent_from_target"));
        placement.position_mm = placement.parent_from_target->translation();
      } else {
        placement.position_mm = !placement.on_drill && t.has("position_in_femur_mm") ? t.vector3("position_in_femur_mm")
                                                                                     : t.vector3("position_mm");
      }
      collect(t, warnings);
      s.ir_targets.push_back(placement);
    }
  }
}

void readTof(const JsonObjectReader& root, Scenario& s, std::vector<std::string>& warnings) {
  if (auto tof = root.optionalObject("tof")) {
    TofSpec& t = s.tof;
    t.enabled = tof->boolean("enabled", t.enabled);
    t.sensor = tof->string("sensor", t.sensor);
    if (t.sensor != "hololens1" && t.sensor != "hololens2") tof->fail("sensor", "use hololens1 or hololens2");
    t.distance_mm = positive(*tof, "distance_mm", t.distance_mm, 3000);
    if (tof->has("rate_hz")) t.rate_hz = positive(*tof, "rate_hz", 30, 120);
    t.depth_noise_mm = tof->number("depth_noise_mm", t.depth_noise_mm);
    if (t.depth_noise_mm < 0 || t.depth_noise_mm > 50) tof->fail("depth_noise_mm", "must be in [0, 50]");
    t.spurious_reflections = static_cast<int>(tof->number("spurious_reflections", t.spurious_reflections));
    if (t.spurious_reflections < 0 || t.spurious_reflections > 1000) tof->fail("spurious_reflections", "must be in [0, 1000]");
    t.saturated_invalid_fraction = tof->number("saturated_invalid_fraction", t.saturated_invalid_fraction);
    t.flying_pixel_fraction = tof->number("flying_pixel_fraction", t.flying_pixel_fraction);
    for (const char* key : {"saturated_invalid_fraction", "flying_pixel_fraction"}) {
      const double v = tof->number(key, 0);
      if (v < 0 || v > 1) tof->fail(key, "must be in [0, 1]");
    }
    collect(*tof, warnings);
  }
}

void readStereo(const JsonObjectReader& root, Scenario& s, std::vector<std::string>& warnings) {
  if (auto stereo = root.optionalObject("stereo")) {
    StereoSpec& st = s.stereo;
    st.enabled = stereo->boolean("enabled", st.enabled);
    st.sensor = stereo->string("sensor", st.sensor);
    if (st.sensor != "pinhole" && st.sensor != "hololens2") stereo->fail("sensor", "use pinhole or hololens2");
    st.baseline_mm = positive(*stereo, "baseline_mm", st.baseline_mm, 1000);
    st.focal_px = positive(*stereo, "focal_px", st.focal_px, 5000);
    st.rate_hz = positive(*stereo, "rate_hz", st.rate_hz, 120);
    st.noise = stereo->number("noise", st.noise);
    if (st.noise < 0 || st.noise > 50) stereo->fail("noise", "must be in [0, 50]");
    st.spurious_reflections = static_cast<int>(stereo->number("spurious_reflections", st.spurious_reflections));
    if (st.spurious_reflections < 0 || st.spurious_reflections > 1000)
      stereo->fail("spurious_reflections", "must be in [0, 1000]");
    collect(*stereo, warnings);
  }
}

// One sphere of an IR target hidden from the headset by a dark disc in front of it.
void readSphereOccluder(const JsonObjectReader& root, Scenario& s, std::vector<std::string>& warnings) {
  auto occluder = root.optionalObject("sphere_occluder");
  if (!occluder) return;
  SphereOccluderSpec& o = s.sphere_occluder;
  o.enabled = occluder->boolean("enabled", true);
  o.target = occluder->string("target", s.ir_targets.empty() ? "" : s.ir_targets.front().definition.name);
  const auto placed = std::find_if(s.ir_targets.begin(), s.ir_targets.end(),
                                   [&](const IrTargetPlacement& p) { return p.definition.name == o.target; });
  if (placed == s.ir_targets.end()) occluder->fail("target", "no IR target named '" + o.target + "' in the scenario");
  o.sphere = wholeNumber(*occluder, "sphere", o.sphere, 0, static_cast<int>(placed->definition.spheres_mm.size()) - 1);
  o.radius_mm = positive(*occluder, "radius_mm", o.radius_mm, 200);
  o.gap_mm = positive(*occluder, "gap_mm", o.gap_mm, 1000);
  o.start_s = inRange(*occluder, "start_s", o.start_s, 0, 1e9);
  o.end_s = inRange(*occluder, "end_s", o.end_s, o.start_s, 1e9);
  collect(*occluder, warnings);
}

// The digitizer, and the plan's fiducials it touches when it is enabled.
void readDigitizer(const JsonObjectReader& root, const std::filesystem::path& base, Scenario& s,
                   std::vector<std::string>& warnings) {
  if (auto dig = root.optionalObject("digitizer")) {
    DigitizerSpec& d = s.digitizer;
    d.enabled = dig->boolean("enabled", d.enabled);
    if (dig->has("plan")) d.plan = resolve(dig->string("plan"), base);
    d.noise_mm = dig->number("noise_mm", d.noise_mm);
    if (d.noise_mm < 0 || d.noise_mm > 10) dig->fail("noise_mm", "must be in [0, 10]");
    d.rate_hz = positive(*dig, "rate_hz", d.rate_hz, 1000);
    d.start_s = dig->number("start_s", d.start_s);
    if (d.start_s < 0) dig->fail("start_s", "must be >= 0");
    d.dwell_s = positive(*dig, "dwell_s", d.dwell_s, 60);
    d.move_s = positive(*dig, "move_s", d.move_s, 60);
    collect(*dig, warnings);
    if (d.enabled) {
      try {
        s.fiducials_mm = planFiducials(plan::loadPlan(d.plan, {.check_model = false}).plan);
      } catch (const Error& e) {
        dig->fail("plan", e.what());
      }
      if (s.fiducials_mm.empty()) dig->fail("plan", "the plan has no fiducials to touch");
    }
  }
}

void readDepthCamera(const JsonObjectReader& root, Scenario& s, std::vector<std::string>& warnings) {
  if (auto cam = root.optionalObject("depth_camera")) {
    DepthCameraSpec& d = s.depth_camera;
    d.enabled = cam->boolean("enabled", d.enabled);
    d.distance_mm = positive(*cam, "distance_mm", d.distance_mm, 3000);
    d.rate_hz = positive(*cam, "rate_hz", d.rate_hz, 120);
    d.noise_coefficient_per_mm = cam->number("noise_coefficient_per_mm", d.noise_coefficient_per_mm);
    d.quantisation_at_5m_mm = cam->number("quantisation_at_5m_mm", d.quantisation_at_5m_mm);
    d.grazing_limit_deg = positive(*cam, "grazing_limit_deg", d.grazing_limit_deg, 90);
    d.missing_fraction = cam->number("missing_fraction", d.missing_fraction);
    if (d.noise_coefficient_per_mm < 0 || d.quantisation_at_5m_mm < 0 || d.missing_fraction < 0 || d.missing_fraction > 1)
      cam->fail("", "noise, quantisation and missing_fraction must be >= 0 (missing_fraction <= 1)");
    collect(*cam, warnings);
  }
}

void readColorCameras(const JsonObjectReader& root, Scenario& s, std::vector<std::string>& warnings) {
  if (auto cam = root.optionalObject("color_camera")) {
    readColorCamera(*cam, s.color_camera);
    collect(*cam, warnings);
  }
  if (auto cam = root.optionalObject("pv_camera")) {
    readColorCamera(*cam, s.pv_camera);
    collect(*cam, warnings);
  }
}

// drill.touch_fiducials: names of the drill plan's fiducials, touched in the order given.
void readTouchFiducials(const JsonObjectReader& drill, Scenario& s) {
  DrillSpec& d = s.drill;
  const auto fiducials = planFiducials(plan::loadPlan(d.plan, {.check_model = false}).plan);
  for (const auto& item : drill.array("touch_fiducials")) {
    const auto it = item.is_string() ? std::find_if(fiducials.begin(), fiducials.end(),
                                                     [&](const auto& f) { return f.first == item.get<std::string>(); })
                                     : fiducials.end();
    if (it == fiducials.end())
      drill.fail("touch_fiducials", "'" + item.dump() + "' is not a fiducial of " + d.plan.string());
    d.touch_fiducials.push_back(it->first);
    s.touch_points_mm.push_back(it->second);
  }
}

void readDrill(const JsonObjectReader& root, const std::filesystem::path& base, Scenario& s,
               std::vector<std::string>& warnings) {
  const std::string& name = root.file();  // the file that the nested readers' errors name
  if (auto drill = root.optionalObject("drill")) {
    DrillSpec& d = s.drill;
    d.enabled = drill->boolean("enabled", d.enabled);
    if (drill->has("plan")) {
      d.plan = resolve(drill->string("plan"), base);
      try {
        const plan::Plan p = plan::loadPlan(d.plan, {.check_model = false}).plan;
        s.entry_mm = p.entry_mm;
        s.direction = p.direction;
      } catch (const Error& e) {
        drill->fail("plan", e.what());
      }
    }
    if (drill->has("cube")) {
      d.cube_file = resolve(drill->string("cube"), base);
      try {
        d.cube = model::loadMarker(d.cube_file);
      } catch (const Error& e) {
        drill->fail("cube", e.what());
      }
    }
    if (drill->has("drill_from_cube"))
      d.drill_from_cube = geometry::readRowMajorPose(drill->array("drill_from_cube"), name, drill->fieldPath("drill_from_cube"));
    d.start_s = inRange(*drill, "start_s", d.start_s, 0, 3600);
    d.approach_s = positive(*drill, "approach_s", d.approach_s, 600);
    d.hold_s = inRange(*drill, "hold_s", d.hold_s, 0, 3600);
    d.advance_mm = inRange(*drill, "advance_mm", d.advance_mm, 0, 100);
    d.advance_s = positive(*drill, "advance_s", d.advance_s, 600);
    d.start_distance_mm = inRange(*drill, "start_distance_mm", d.start_distance_mm, 0, 1000);
    d.start_offset_mm = inRange(*drill, "start_offset_mm", d.start_offset_mm, 0, 500);
    d.start_angle_deg = inRange(*drill, "start_angle_deg", d.start_angle_deg, 0, 90);
    d.final_offset_mm = inRange(*drill, "final_offset_mm", d.final_offset_mm, 0, 100);
    d.final_angle_deg = inRange(*drill, "final_angle_deg", d.final_angle_deg, 0, 90);
    d.tremor_mm = inRange(*drill, "tremor_mm", d.tremor_mm, 0, 10);
    d.tremor_deg = inRange(*drill, "tremor_deg", d.tremor_deg, 0, 10);
    d.prepare_s = inRange(*drill, "prepare_s", d.prepare_s, 0, 3600);
    d.pivot_s = inRange(*drill, "pivot_s", d.pivot_s, 0, 600);
    d.pivot_deg = inRange(*drill, "pivot_deg", d.pivot_deg, 1, 60);
    d.spin_s = inRange(*drill, "spin_s", d.spin_s, 0, 600);
    d.spin_deg = inRange(*drill, "spin_deg", d.spin_deg, 1, 180);
    d.touch_dwell_s = positive(*drill, "touch_dwell_s", d.touch_dwell_s, 60);
    d.touch_move_s = positive(*drill, "touch_move_s", d.touch_move_s, 60);
    if (drill->has("touch_fiducials")) readTouchFiducials(*drill, s);
    if (d.start_s < d.preparationEnd_s())
      drill->fail("start_s", "the approach must start after the preparation, at " + std::to_string(d.preparationEnd_s()) +
                                 " s or later");
    collect(*drill, warnings);
  }
}

void readOccluders(const JsonObjectReader& root, Scenario& s, std::vector<std::string>& warnings) {
  const std::string& name = root.file();  // the file that the nested readers' errors name
  if (root.has("occluders")) {
    const nlohmann::json& list = root.array("occluders");
    if (list.size() > 32) root.fail("occluders", "at most 32 occluders");
    for (size_t i = 0; i < list.size(); ++i) {
      const JsonObjectReader o(list[i], name, "occluders[" + std::to_string(i) + "]");
      OccluderSpec occluder;
      occluder.kind = o.string("kind", occluder.kind);
      if (occluder.kind != "hand" && occluder.kind != "instrument") o.fail("kind", "use hand or instrument");
      occluder.start_s = inRange(o, "start_s", occluder.start_s, 0, 3600);
      occluder.duration_s = positive(o, "duration_s", occluder.duration_s, 3600);
      occluder.travel_mm = inRange(o, "travel_mm", occluder.travel_mm, 0, 3000);
      occluder.position = inRange(o, "position", occluder.position, 0.05, 0.95);
      occluder.hold_s = inRange(o, "hold_s", occluder.hold_s, 0, 3600);
      collect(o, warnings);
      s.occluders.push_back(occluder);
    }
  }
}

void readMarkers(const JsonObjectReader& root, const std::filesystem::path& base, Scenario& s,
                 std::vector<std::string>& warnings) {
  if (auto m = root.optionalObject("marker1")) {
    s.marker1 = readMarker(*m, s.marker1, base);
    collect(*m, warnings);
  }
  if (auto m = root.optionalObject("marker2")) {
    s.marker2 = readMarker(*m, s.marker2, base);
    collect(*m, warnings);
  }
}

void readHeadset(const JsonObjectReader& root, Scenario& s, std::vector<std::string>& warnings) {
  if (auto h = root.optionalObject("headset")) {
    s.headset.glance_marker2_s = inRange(*h, "glance_marker2_s", s.headset.glance_marker2_s, 0, 3600);
    s.headset.watch_drill_preparation = h->boolean("watch_drill_preparation", s.headset.watch_drill_preparation);
    s.headset.turn_s = positive(*h, "turn_s", s.headset.turn_s, 60);
    const DrillSpec& d = s.drill;
    if (s.headset.watch_drill_preparation && !(d.enabled && d.preparationEnd_s() > 0))
      h->fail("watch_drill_preparation", "the drill has no preparation to watch (drill.pivot_s, spin_s or touch_fiducials)");
    // The glance at marker2 and the turn from it end before the preparation begins.
    if (s.headset.watch_drill_preparation && s.headset.glance_marker2_s > 0 &&
        d.prepare_s < s.headset.glance_marker2_s + s.headset.turn_s)
      h->fail("watch_drill_preparation", "the drill's preparation (prepare_s " + std::to_string(d.prepare_s) +
                                             ") starts before the glance at marker2 and the turn from it end (" +
                                             std::to_string(s.headset.glance_marker2_s + s.headset.turn_s) + " s)");
    s.headset.pose_rate_hz = inRange(*h, "pose_rate_hz", s.headset.pose_rate_hz, 0, 1000);
    s.headset.pose_noise_mm = inRange(*h, "pose_noise_mm", s.headset.pose_noise_mm, 0, 50);
    s.headset.pose_noise_deg = inRange(*h, "pose_noise_deg", s.headset.pose_noise_deg, 0, 10);
    collect(*h, warnings);
  }
}

void readHandEyeViews(const JsonObjectReader& v, Scenario& s, std::vector<std::string>& warnings) {
  RobotSpec::HandEyeViews& h = s.robot.hand_eye_views;
  h.count = v.integer("count");
  if (h.count < 3 || h.count > 100) v.fail("count", "3 to 100 views");
  if (!s.robot.arm || s.robot.workstation_control) v.fail("count", "the views need the arm under the scenario's control (arm: true)");
  h.start_s = inRange(v, "start_s", h.start_s, 0, 3600);
  h.dwell_s = inRange(v, "dwell_s", h.dwell_s, 0.2, 60);
  h.distance_mm = inRange(v, "distance_mm", h.distance_mm, 150, 1500);
  h.distance_jitter_mm = inRange(v, "distance_jitter_mm", h.distance_jitter_mm, 0, 0.5 * h.distance_mm);
  h.cone_deg = inRange(v, "cone_deg", h.cone_deg, 0, 70);
  h.roll_deg = inRange(v, "roll_deg", h.roll_deg, 0, 180);
  if (v.has("seed")) h.seed = static_cast<std::uint64_t>(v.integer("seed"));
  h.board = v.string("board", h.board);
  if (h.board != "marker1" && h.board != "marker2") v.fail("board", "marker1 or marker2, not '" + h.board + "'");
  if (!(h.board == "marker1" ? s.marker1 : s.marker2).enabled) v.fail("board", "the views look at " + h.board + ", which the scenario disables");
  collect(v, warnings);
}

void readRobot(const JsonObjectReader& root, const std::filesystem::path& base, Scenario& s, std::vector<std::string>& warnings) {
  const std::string& name = root.file();  // the file that the nested readers' errors name
  if (auto r = root.optionalObject("robot")) {
    s.robot.enabled = r->boolean("enabled", s.robot.enabled);
    s.robot.rate_hz = positive(*r, "rate_hz", s.robot.rate_hz, 1000);
    if (r->has("ee_from_cam"))
      s.robot.ee_from_cam = geometry::readRowMajorPose(r->array("ee_from_cam"), name, r->fieldPath("ee_from_cam"));
    s.robot.avoid_occlusion = r->boolean("avoid_occlusion", s.robot.avoid_occlusion);
    s.robot.arm = r->boolean("arm", s.robot.arm || s.robot.avoid_occlusion);
    if (s.robot.avoid_occlusion && !s.robot.arm) r->fail("arm", "avoid_occlusion needs the arm (arm: true)");
    if (r->has("control")) {
      const std::string control = r->string("control");
      if (control != "scenario" && control != "workstation") r->fail("control", "'scenario' or 'workstation', not '" + control + "'");
      s.robot.workstation_control = control == "workstation";
      if (s.robot.workstation_control && s.robot.avoid_occlusion)
        r->fail("control", "the workstation controls the arm: the scenario's own avoid_occlusion is off");
      if (s.robot.workstation_control) s.robot.arm = true;
    }
    s.robot.arm_velocity_scale = positive(*r, "arm_velocity_scale", s.robot.arm_velocity_scale, 1);
    s.robot.avoid_femur_radius_mm = positive(*r, "avoid_femur_radius_mm", s.robot.avoid_femur_radius_mm, 300);
    if (r->has("pushes")) {
      const nlohmann::json& list = r->array("pushes");
      if (list.size() > 64) r->fail("pushes", "at most 64 pushes");
      if (!s.robot.arm && !list.empty()) r->fail("pushes", "hand guiding needs the arm (arm: true)");
      for (size_t i = 0; i < list.size(); ++i) {
        const JsonObjectReader p(list[i], name, r->fieldPath("pushes") + "[" + std::to_string(i) + "]");
        ArmPush push;
        push.start_s = inRange(p, "start_s", push.start_s, 0, 3600);
        push.duration_s = positive(p, "duration_s", push.duration_s, 60);
        if (p.has("force_n")) push.force_n = p.vector3("force_n");
        if (p.has("torque_nm")) push.torque_nm = p.vector3("torque_nm");
        if (!(push.force_n.norm() <= 100)) p.fail("force_n", "at most 100 N (a hand's push)");
        if (!(push.torque_nm.norm() <= 10)) p.fail("torque_nm", "at most 10 N m");
        collect(p, warnings);
        s.robot.pushes.push_back(push);
      }
    }
    if (auto v = r->optionalObject("hand_eye_views")) readHandEyeViews(*v, s, warnings);
    if (r->has("hand_eye_calibration")) s.robot.hand_eye_calibration = resolve(r->string("hand_eye_calibration"), base);
    collect(*r, warnings);
  }
}

// Checks across sections, once all are read: a drill target needs the drill, and target names are unique.
void readCalibrationErrors(const JsonObjectReader& root, Scenario& s, std::vector<std::string>& warnings) {
  auto e = root.optionalObject("calibration_errors");
  if (!e) return;
  CalibrationErrorSpec& c = s.calibration_errors;
  c.scale = inRange(*e, "scale", c.scale, 0, 10);
  c.seed = static_cast<std::uint64_t>(wholeNumber(*e, "seed", static_cast<int>(c.seed), 0, 1 << 30));
  auto sigma = [&](const char* key, geometry::CalibrationSigma& value) {
    if (auto t = e->optionalObject(key)) {
      value.mm = inRange(*t, "mm", value.mm, 0, 50);
      value.deg = inRange(*t, "deg", value.deg, 0, 10);
      collect(*t, warnings);
    }
  };
  sigma("holo_from_tof", c.holo_from_tof);
  sigma("holo_from_stereo_left", c.holo_from_stereo_left);
  sigma("holo_from_pv", c.holo_from_pv);
  sigma("cam_from_cam_rgb", c.cam_from_cam_rgb);
  sigma("base_from_marker2", c.base_from_marker2);
  collect(*e, warnings);
}

void checkIrTargets(const JsonObjectReader& root, const Scenario& s) {
  for (size_t i = 0; i < s.ir_targets.size(); ++i)
    if (s.ir_targets[i].on_drill && !s.drill.enabled)
      root.fail("ir_targets[" + std::to_string(i) + "].attached_to", "the target is on the drill, but the drill is disabled");
  for (size_t i = 0; i < s.ir_targets.size(); ++i)
    for (size_t j = 0; j < i; ++j)
      if (s.ir_targets[i].definition.name == s.ir_targets[j].definition.name)
        root.fail("ir_targets[" + std::to_string(i) + "]",
                  "target '" + s.ir_targets[i].definition.name + "' is placed twice (each target needs its own name)");
}

}  // namespace

Scenario defaultScenario(const std::filesystem::path& resource_dir) {
  Scenario s;
  s.name = "default";
  s.femur_model = resource_dir / "models/femur_right_mm.stl";
  s.digitizer.plan = resource_dir / "../plans/demo.plan.json";
  IrTargetPlacement target;
  target.definition_file = resource_dir / "tools/ir_target_femur.json";
  target.definition = model::loadIrTarget(target.definition_file);
  // On a post 45 mm anterior of the proximal shaft, below the greater trochanter (femur frame, +x anterior).
  target.position_mm = {80, -60, -10};
  s.ir_targets.push_back(target);

  s.pv_camera.width = 960;  // a HoloLens 2 photo-video profile (960x540 at 30 Hz), about 65 degrees wide
  s.pv_camera.height = 540;
  s.pv_camera.focal_px = 760;
  s.marker1.definition_file = resource_dir / "tools/marker1.json";
  s.marker1.definition = model::loadMarker(s.marker1.definition_file);
  s.marker2.definition_file = resource_dir / "tools/marker2.json";
  s.marker2.definition = model::loadMarker(s.marker2.definition_file);
  s.drill.plan = s.digitizer.plan;
  s.drill.cube_file = resource_dir / "tools/drill_cube.json";
  s.drill.cube = model::loadMarker(s.drill.cube_file);
  // The cube sits on a post 60 mm above the drill's axis, 150 mm behind the tip, turned 45 degrees about the post and
  // tilted 20 degrees towards the surgeon, so that the headset sees it corner-on: two or three tags at once, whose
  // joint fit has none of a single face-on tag's two-fold ambiguity and a third of its depth error.
  s.drill.drill_from_cube = geometry::Rigid3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, -60, -150)) *
                            geometry::Rigid3::fromAxisAngle(Eigen::Vector3d(kPi / 2, 0, 0)) *
                            geometry::Rigid3::fromAxisAngle(Eigen::Vector3d(0, 0, kPi / 4)) *
                            geometry::Rigid3::fromAxisAngle(Eigen::Vector3d(kPi / 9, 0, 0));
  const plan::Plan demo = plan::loadPlan(s.drill.plan, {.check_model = false}).plan;
  s.entry_mm = demo.entry_mm;
  s.direction = demo.direction;
  // The camera 90 mm out along the flange's axis, 40 mm off it, turned 90 degrees about it.
  s.robot.ee_from_cam = geometry::Rigid3(Eigen::Quaterniond(Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitZ())),
                                         Eigen::Vector3d(0, 40, 90));
  return s;
}

double DrillSpec::preparationEnd_s() const {
  const double touches = touch_fiducials.empty() ? 0.0
                                                 : static_cast<double>(touch_fiducials.size()) * (touch_dwell_s + touch_move_s) + touch_move_s;
  const double total = pivot_s + spin_s + touches;
  return total > 0 ? prepare_s + total : 0.0;
}

LoadedScenario loadScenario(const std::filesystem::path& file, const std::filesystem::path& resource_dir) {
  const std::string name = file.string();
  const nlohmann::json root_value = readJsonFile(file);
  const JsonObjectReader root(root_value, name);
  if (!root.has("version")) root.fail("version", "missing (this hipnav reads scenario version 1)");
  if (root.integer("version") != kScenarioFormatVersion)
    root.fail("version", "unsupported scenario version (this hipnav reads 1)");
  const std::filesystem::path base = file.parent_path().empty() ? "." : file.parent_path();

  LoadedScenario loaded;
  Scenario& s = loaded.scenario;
  s = defaultScenario(resource_dir);
  readRun(root, file, s);
  readFemur(root, base, s, loaded.warnings);
  readMotion(root, s, loaded.warnings);
  readIrTargets(root, base, s, loaded.warnings);
  readTof(root, s, loaded.warnings);
  readStereo(root, s, loaded.warnings);
  readSphereOccluder(root, s, loaded.warnings);
  readDigitizer(root, base, s, loaded.warnings);
  readDepthCamera(root, s, loaded.warnings);
  readColorCameras(root, s, loaded.warnings);
  readDrill(root, base, s, loaded.warnings);
  readOccluders(root, s, loaded.warnings);
  readMarkers(root, base, s, loaded.warnings);
  readHeadset(root, s, loaded.warnings);
  readRobot(root, base, s, loaded.warnings);
  readCalibrationErrors(root, s, loaded.warnings);
  if (root.has("rig_calibration")) {
    s.rig_calibration = resolve(root.string("rig_calibration"), base);
    if (!std::filesystem::is_regular_file(s.rig_calibration)) root.fail("rig_calibration", "no such file: " + s.rig_calibration.string());
  }
  checkIrTargets(root, s);
  collect(root, loaded.warnings);
  return loaded;
}

}  // namespace hipnav::sim
