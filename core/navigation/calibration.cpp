// Rig and drill calibration files.
#include "navigation/calibration.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>

#include "base/error.h"
#include "base/file_io.h"
#include "base/json_reader.h"
#include "geometry/pose_json.h"

namespace hipnav::navigation {

using geometry::readRowMajorPose;
using geometry::rowMajorJson;

namespace {

constexpr const char* kRigFields[] = {"holo_from_tof", "holo_from_pv", "holo_from_stereo_left", "cam_from_cam_rgb", "base_from_marker2", "ee_from_cam"};

bool isRigField(const std::string& name) {
  return std::find_if(std::begin(kRigFields), std::end(kRigFields), [&](const char* f) { return name == f; }) != std::end(kRigFields);
}

// A transform's error, {"mm": ..., "deg": ...}, 1 sigma per axis, optionally "about_mm": [x, y, z] (where the
// translation's sigma holds) and "relative_to": the rig transform it was calibrated against.
geometry::CalibrationSigma readSigma(const JsonObjectReader& t) {
  geometry::CalibrationSigma value{t.number("mm"), t.number("deg")};
  if (!(value.mm >= 0 && value.mm <= 100)) t.fail("mm", "must be in [0, 100]");
  if (!(value.deg >= 0 && value.deg <= 20)) t.fail("deg", "must be in [0, 20]");
  if (t.has("about_mm")) {
    value.about_mm = t.vector3("about_mm");
    if (!(value.about_mm.norm() <= 5000)) t.fail("about_mm", "must lie within 5 m of the frame's origin");
  }
  value.relative_to = t.string("relative_to", "");
  if (!value.relative_to.empty() && !isRigField(value.relative_to)) t.fail("relative_to", "not a rig transform");
  return value;
}

nlohmann::json sigmaJson(const geometry::CalibrationSigma& value) {
  nlohmann::json j = {{"mm", value.mm}, {"deg", value.deg}};
  if (!value.about_mm.isZero()) j["about_mm"] = {value.about_mm.x(), value.about_mm.y(), value.about_mm.z()};
  if (!value.relative_to.empty()) j["relative_to"] = value.relative_to;
  return j;
}

}  // namespace

RigCalibration parseRigCalibration(const nlohmann::json& value, const std::string& source) {
  const JsonObjectReader r(value, source, "calibration");
  RigCalibration c;
  auto pose = [&](const char* key) {
    if (r.has(key)) return readRowMajorPose(r.array(key), source, r.fieldPath(key));
    c.missing.insert(key);
    return geometry::Rigid3();
  };
  c.holo_from_tof = pose("holo_from_tof");
  c.holo_from_pv = pose("holo_from_pv");
  c.holo_from_stereo_left = pose("holo_from_stereo_left");
  c.cam_from_cam_rgb = pose("cam_from_cam_rgb");
  c.base_from_marker2 = pose("base_from_marker2");
  if (r.has("ee_from_cam")) c.ee_from_cam = pose("ee_from_cam");
  if (auto sigma = r.optionalObject("sigma")) {
    for (const char* field : {"holo_from_tof", "holo_from_pv", "holo_from_stereo_left", "cam_from_cam_rgb", "base_from_marker2", "ee_from_cam"}) {
      if (const auto t = sigma->optionalObject(field)) c.sigma[field] = readSigma(*t);
    }
  }
  return c;
}

void requireRigFields(const RigCalibration& rig, const std::vector<std::string>& fields, const std::string& who) {
  std::string lacking;
  for (const std::string& f : fields)
    if (rig.missing.count(f)) lacking += (lacking.empty() ? "" : ", ") + f;
  if (!lacking.empty())
    throw InvalidInput(who + " needs the rig's " + lacking + ", which its calibration does not give (a device that does not report " +
                       "it: give it with --rig-calibration)");
}

std::optional<geometry::CalibrationSigma> RigCalibration::sigmaOf(const std::string& field) const {
  const auto it = sigma.find(field);
  if (it == sigma.end()) return std::nullopt;
  return it->second;
}

geometry::CalibrationSigma factorySigma(const std::string& field) {
  static const std::map<std::string, geometry::CalibrationSigma> figures = {
      {"holo_from_tof", {1.0, 0.2}}, {"holo_from_stereo_left", {0.5, 0.1}}, {"holo_from_pv", {2.0, 0.25}},
      {"cam_from_cam_rgb", {1.5, 0.25}}};
  const auto it = figures.find(field);
  if (it == figures.end()) throw InvalidInput("no factory error is known for the rig's " + field);
  return it->second;
}

geometry::CalibrationSigma RigCalibration::sigmaOrFactory(const std::string& field) const {
  return sigmaOf(field).value_or(factorySigma(field));
}

nlohmann::json rigCalibrationJson(const RigCalibration& c) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [field, pose] : {std::pair{"holo_from_tof", &c.holo_from_tof}, {"holo_from_pv", &c.holo_from_pv},
                                    {"holo_from_stereo_left", &c.holo_from_stereo_left}, {"cam_from_cam_rgb", &c.cam_from_cam_rgb},
                                    {"base_from_marker2", &c.base_from_marker2}})
    if (!c.missing.count(field)) j[field] = geometry::rowMajorJson(*pose);
  if (c.ee_from_cam) j["ee_from_cam"] = geometry::rowMajorJson(*c.ee_from_cam);
  for (const auto& [field, value] : c.sigma) j["sigma"][field] = sigmaJson(value);
  return j;
}

RigCalibration rigCalibrationFromMetadata(const std::string& metadata_json, const std::string& source) {
  nlohmann::json metadata;
  try {
    metadata = nlohmann::json::parse(metadata_json);
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(source, "metadata", std::string("not JSON: ") + e.what());
  }
  if (!metadata.is_object() || !metadata.contains("calibration"))
    throw FormatError(source, "metadata.calibration", "the recording carries no rig calibration");
  return parseRigCalibration(metadata["calibration"], source);
}

namespace {

constexpr const char* kRigCalibrationFormat = "hipnav-rig-calibration";

}  // namespace

RigCalibrationUpdate loadRigCalibrationUpdate(const std::filesystem::path& file) {
  return parseRigCalibrationUpdate(readJsonFile(file), file.string());
}

RigCalibrationUpdate parseRigCalibrationUpdate(const nlohmann::json& root, const std::string& name) {
  const JsonObjectReader r(root, name);
  if (r.string("format") != kRigCalibrationFormat) r.fail("format", std::string("expected '") + kRigCalibrationFormat + "'");
  if (const int version = r.integer("version"); version != kRigCalibrationFileVersion)
    r.fail("version", "unsupported version " + std::to_string(version) + " (this build reads " + std::to_string(kRigCalibrationFileVersion) + ")");
  RigCalibrationUpdate u;
  for (const auto& [key, value] : root.items()) {
    if (key == "format" || key == "version" || key == "sigma" || key == "source") continue;
    if (!isRigField(key)) r.fail(key, "not a rig transform (holo_from_tof, holo_from_pv, holo_from_stereo_left, cam_from_cam_rgb, base_from_marker2, ee_from_cam)");
    u.poses[key] = readRowMajorPose(r.array(key), name, key);
  }
  if (u.poses.empty()) r.fail("format", "the file holds no rig transform");
  if (auto sigma = r.optionalObject("sigma"))
    for (const auto& [key, pose] : u.poses) {
      if (const auto t = sigma->optionalObject(key)) u.sigma[key] = readSigma(*t);
    }
  if (auto source = r.optionalObject("source"))
    for (const auto& [key, pose] : u.poses) u.source[key] = source->string(key, "");
  return u;
}

void saveRigCalibrationUpdate(const RigCalibrationUpdate& u, const std::filesystem::path& file) {
  nlohmann::json j = {{"format", kRigCalibrationFormat}, {"version", kRigCalibrationFileVersion}};
  for (const auto& [key, pose] : u.poses) {
    if (!isRigField(key)) throw InvalidInput(file.string() + ": '" + key + "' is not a rig transform");
    j[key] = rowMajorJson(pose);
  }
  for (const auto& [key, value] : u.sigma) j["sigma"][key] = sigmaJson(value);
  for (const auto& [key, value] : u.source) j["source"][key] = value;
  writeJsonFile(file, j);
}

void applyRigCalibrationUpdate(RigCalibration& rig, const RigCalibrationUpdate& u) {
  for (const auto& [key, pose] : u.poses) {
    if (key == "holo_from_tof") rig.holo_from_tof = pose;
    else if (key == "holo_from_pv") rig.holo_from_pv = pose;
    else if (key == "holo_from_stereo_left") rig.holo_from_stereo_left = pose;
    else if (key == "cam_from_cam_rgb") rig.cam_from_cam_rgb = pose;
    else if (key == "base_from_marker2") rig.base_from_marker2 = pose;
    else if (key == "ee_from_cam") rig.ee_from_cam = pose;
    else throw InvalidInput("rig calibration: '" + key + "' is not a rig transform");
    rig.missing.erase(key);
    // The update's own figure, or none (the factory's sigma was for the factory's transform).
    if (const auto it = u.sigma.find(key); it != u.sigma.end()) rig.sigma[key] = it->second;
    else rig.sigma.erase(key);
  }
}

MarkerGeometry markerGeometry(const model::IrTargetDefinition& target) {
  return {"ir_target", {}, target.spheres_mm};
}

MarkerGeometry markerGeometry(const model::MarkerDefinition& marker) {
  MarkerGeometry g{"tags", {}, {}};
  for (const model::TagPlacement& tag : marker.tags) {
    g.tag_ids.push_back(tag.id);
    const double h = tag.size_mm / 2;
    for (const auto& [x, y] : {std::pair{-h, -h}, {h, -h}, {h, h}, {-h, h}})
      g.points_mm.push_back(tag.marker_from_tag * Eigen::Vector3d(x, y, 0));
  }
  return g;
}

std::optional<std::string> geometryMismatch(const MarkerGeometry& made, const MarkerGeometry& used, double tolerance_mm) {
  if (made.kind != used.kind) return "it was made with " + made.kind + ", the drill is tracked by " + used.kind;
  if (made.tag_ids != used.tag_ids) return "it was made with other tags";
  if (made.points_mm.size() != used.points_mm.size())
    return "it was made with " + std::to_string(made.points_mm.size()) + " points, the marker has " + std::to_string(used.points_mm.size());
  for (std::size_t i = 0; i < made.points_mm.size(); ++i)
    if (const double d = (made.points_mm[i] - used.points_mm[i]).norm(); d > tolerance_mm)
      return "its point " + std::to_string(i) + " is " + std::to_string(d) + " mm from the marker's (tolerance " +
             std::to_string(tolerance_mm) + " mm)";
  return std::nullopt;
}

namespace {

MarkerGeometry readMarkerGeometry(const JsonObjectReader& r) {
  MarkerGeometry g;
  g.kind = r.string("kind");
  if (g.kind != "ir_target" && g.kind != "tags") r.fail("kind", "must be ir_target or tags, not '" + g.kind + "'");
  if (r.has("tag_ids"))
    for (const nlohmann::json& id : r.array("tag_ids")) {
      if (!id.is_number_integer()) r.fail("tag_ids", "must hold integers");
      g.tag_ids.push_back(id.get<int>());
    }
  for (const nlohmann::json& p : r.array("points_mm")) {
    if (!p.is_array() || p.size() != 3 || !p[0].is_number() || !p[1].is_number() || !p[2].is_number())
      r.fail("points_mm", "each point must be [x, y, z]");
    g.points_mm.emplace_back(p[0].get<double>(), p[1].get<double>(), p[2].get<double>());
    if (!g.points_mm.back().allFinite()) r.fail("points_mm", "must be finite");
  }
  if (g.points_mm.empty()) r.fail("points_mm", "empty");
  if (g.kind == "tags" && g.points_mm.size() != 4 * g.tag_ids.size()) r.fail("points_mm", "must hold 4 corners per tag");
  return g;
}

nlohmann::json markerGeometryJson(const MarkerGeometry& g) {
  nlohmann::json points = nlohmann::json::array();
  for (const Eigen::Vector3d& p : g.points_mm) points.push_back({p.x(), p.y(), p.z()});
  nlohmann::json j = {{"kind", g.kind}, {"points_mm", points}};
  if (g.kind == "tags") j["tag_ids"] = g.tag_ids;
  return j;
}

}  // namespace

DrillCalibration loadDrillCalibration(const std::filesystem::path& file) {
  return parseDrillCalibration(readJsonFile(file), file.string());
}

DrillCalibration parseDrillCalibration(const nlohmann::json& root, const std::string& name) {
  const JsonObjectReader r(root, name);
  const int version = r.integer("version");
  if (version < 1 || version > kDrillCalibrationFormatVersion)
    r.fail("version", "unsupported version " + std::to_string(version) + " (this build reads 1 to " +
                          std::to_string(kDrillCalibrationFormatVersion) + ")");
  DrillCalibration c;
  c.marker = r.string("marker");
  if (c.marker.empty()) r.fail("marker", "empty");
  if (version >= 2) c.marker_geometry = readMarkerGeometry(r.object("marker_geometry"));
  c.marker_from_drill = readRowMajorPose(r.array("marker_from_drill"), name, "marker_from_drill");
  c.pivot_rms_mm = r.number("pivot_rms_mm", 0);
  c.axis_off_rms_deg = r.number("axis_off_rms_deg", 0);
  c.spin_deg = r.number("spin_deg", 0);
  c.pivot_poses = r.has("pivot_poses") ? r.integer("pivot_poses") : 0;
  c.spin_poses = r.has("spin_poses") ? r.integer("spin_poses") : 0;
  c.recording = r.string("recording", "");
  return c;
}

double DrillCalibration::tipSigmaMm() const {
  return pivot_poses > 0 ? std::max(0.2, 2.5 * pivot_rms_mm / std::sqrt(double(pivot_poses))) : 0.5;
}

double DrillCalibration::axisSigmaDeg() const {
  return spin_poses > 0 ? std::max(0.2, 1.5 * axis_off_rms_deg / std::sqrt(double(spin_poses))) : 0.5;
}

geometry::PoseCovariance DrillCalibration::covariance() const { return geometry::isotropicCovariance(axisSigmaDeg(), tipSigmaMm()); }

void saveDrillCalibration(const DrillCalibration& c, const std::filesystem::path& file) {
  if (!c.marker_geometry) throw InvalidInput(file.string() + ": a drill calibration is saved with its marker's geometry");
  writeJsonFile(file, {{"version", kDrillCalibrationFormatVersion},
                       {"marker", c.marker},
                       {"marker_geometry", markerGeometryJson(*c.marker_geometry)},
                       {"marker_from_drill", rowMajorJson(c.marker_from_drill)},
                       {"pivot_rms_mm", c.pivot_rms_mm},
                       {"axis_off_rms_deg", c.axis_off_rms_deg},
                       {"spin_deg", c.spin_deg},
                       {"pivot_poses", c.pivot_poses},
                       {"spin_poses", c.spin_poses},
                       {"recording", c.recording}});
}

}  // namespace hipnav::navigation
