// Calibrations the navigation reads: the rig's fixed transforms (from a recording's metadata or a file) and the
// drill's calibration (hipnav-cli calibrate drill), a JSON file of its own, version 1.
#pragma once

#include <filesystem>
#include <map>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "geometry/pose_covariance.h"
#include "geometry/rigid3.h"
#include "model/ir_target.h"
#include "model/marker.h"

namespace hipnav::navigation {

// Fixed transforms between devices' frames, calibrated once per rig.
struct RigCalibration {
  geometry::Rigid3 holo_from_tof;
  geometry::Rigid3 holo_from_pv;
  geometry::Rigid3 holo_from_stereo_left;
  geometry::Rigid3 cam_from_cam_rgb;
  geometry::Rigid3 base_from_marker2;
  std::optional<geometry::Rigid3> ee_from_cam;  // hand-eye calibration, when done
  // Each transform's error (1 sigma) as its calibration reported it or its device's specification states it, by
  // field name ("sigma" in the JSON); where absent the factory's figures apply (factorySigma), never none.
  std::map<std::string, geometry::CalibrationSigma> sigma;
  // Transforms the source did not give (a HoloLens 2 capture knows only its own sensors): left the identity, never
  // to be used; whatever reads the rig calls requireRigFields for the transforms its chain goes through.
  std::set<std::string> missing;
  std::optional<geometry::CalibrationSigma> sigmaOf(const std::string& field) const;
  // The stated error, or the factory's when none is stated (a HoloLens 2 capture, a perfect simulated rig).
  geometry::CalibrationSigma sigmaOrFactory(const std::string& field) const;
};
// The error a transform straight from its device has (1 sigma per axis): a HoloLens 2's and a depth camera's
// factory figures. Estimates, as no vendor publishes them (their sources: docs/scenario-format.md, "Calibration
// errors"; the simulator draws its factory errors from the same figures). Throws InvalidInput for a field with none.
geometry::CalibrationSigma factorySigma(const std::string& field);
// Throws InvalidInput naming `who` and each needed transform the rig lacks.
void requireRigFields(const RigCalibration& rig, const std::vector<std::string>& fields, const std::string& who);
// From a JSON object of row-major 4x4 poses named as the fields (absent ones are `missing`); `source` names it in
// errors (FormatError).
RigCalibration parseRigCalibration(const nlohmann::json& value, const std::string& source);
// The same object (what parseRigCalibration reads), for a recording's metadata.
nlohmann::json rigCalibrationJson(const RigCalibration& rig);
// From a recording's metadata ("calibration"); throws FormatError when it has none.
RigCalibration rigCalibrationFromMetadata(const std::string& metadata_json, const std::string& source);

// A lab's own calibrations of some rig transforms (hipnav-cli calibrate marker2, ...): JSON of format
// "hipnav-rig-calibration", version 1, each field a row-major pose named as RigCalibration's, with its "sigma" and
// the "source" that made it. Applied over the source's calibration (a recording's metadata, the simulator's
// published one), field by field; docs/navigation.md.
constexpr int kRigCalibrationFileVersion = 1;
struct RigCalibrationUpdate {
  std::map<std::string, geometry::Rigid3> poses;
  std::map<std::string, geometry::CalibrationSigma> sigma;
  std::map<std::string, std::string> source;
};
// Throws FileError / FormatError naming the file and the field (an unknown field name is an error: a typo would
// leave the factory's transform in use unnoticed).
RigCalibrationUpdate loadRigCalibrationUpdate(const std::filesystem::path& file);
// The same from parsed JSON; `name` names it in errors.
RigCalibrationUpdate parseRigCalibrationUpdate(const nlohmann::json& root, const std::string& name);
void saveRigCalibrationUpdate(const RigCalibrationUpdate& update, const std::filesystem::path& file);
void applyRigCalibrationUpdate(RigCalibration& rig, const RigCalibrationUpdate& update);

constexpr int kDrillCalibrationFormatVersion = 2;

// The geometry of the marker a drill calibration was made with: a calibration holds only for that marker (the same
// spheres, or the same tags in the same places), so a file made with another is refused, not silently applied.
struct MarkerGeometry {
  std::string kind;                     // "ir_target" (sphere centres) or "tags" (each tag's four corners)
  std::vector<int> tag_ids;             // tags: in the order of their corners
  std::vector<Eigen::Vector3d> points_mm;  // marker frame
};
MarkerGeometry markerGeometry(const model::IrTargetDefinition& target);
MarkerGeometry markerGeometry(const model::MarkerDefinition& marker);
// Why `made` is not `used` (a count, a tag or a point more than tolerance_mm away), or nothing when they match.
std::optional<std::string> geometryMismatch(const MarkerGeometry& made, const MarkerGeometry& used, double tolerance_mm = 0.1);

// Where the drill (tip at the origin, +z its axis) sits in the frame of the marker that tracks it.
struct DrillCalibration {
  std::string marker;                 // "cube" or the IR target's name
  geometry::Rigid3 marker_from_drill;
  double pivot_rms_mm = 0;            // residual of the pivot calibration
  double axis_off_rms_deg = 0;        // of the axis calibration
  double spin_deg = 0;                // the spin seen for the axis calibration
  int pivot_poses = 0;
  int spin_poses = 0;
  std::string recording;              // where it was measured ("session" when calibrated in a live session)
  std::optional<MarkerGeometry> marker_geometry;  // version 2 on; a version 1 file has none and is refused in use
  // Of marker_from_drill: the tip's error (the pivot fit's residual over the poses, times 2.5 for a pivot's usual
  // +-25 degree swing, floor 0.2 mm) and the axis's (the spin's off-axis RMS over its poses, times 1.5, floor
  // 0.2 degrees). A file without those figures gets 0.5 mm and 0.5 degrees. Estimates of the fits' standard errors.
  geometry::PoseCovariance covariance() const;
  double tipSigmaMm() const;
  double axisSigmaDeg() const;
};
// Throws FileError / FormatError naming the file and the field. Reads versions 1 and 2.
DrillCalibration loadDrillCalibration(const std::filesystem::path& file);
DrillCalibration parseDrillCalibration(const nlohmann::json& root, const std::string& name);
void saveDrillCalibration(const DrillCalibration& calibration, const std::filesystem::path& file);

}  // namespace hipnav::navigation
