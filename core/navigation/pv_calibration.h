// The headset's photo-video camera refined against the IR sensor that tracks the spheres (its ToF, or its stereo
// pair's left camera) from a tool carrying both an AprilTag marker (seen by the pv) and an IR sphere target (seen
// by the IR sensor), turned slowly in view of both: the pv calibration tool (resources/tools/
// pv_calibration_plate.json and ir_target_pv_plate.json: four tags on a plate, four spheres around it), or any such
// tool. The factory's pv extrinsics are a few mm and tenths of a degree off the IR sensor's, enough to push a cube
// drill's pose against an IR-tracked femur out of the plan's budget.
//
// Each pv frame that sees the marker pairs with the target's pose interpolated to the frame's instant from the two
// IR frames around it. For every pair ir_from_target_i^-1 * ir_from_pv * pv_from_marker_i = target_from_marker,
// the hand-eye equation (robot/hand_eye.h, base_from_ee = target_from_ir_i, cam_from_marker = pv_from_marker_i):
// its solver gives ir_from_pv and the tool's marker-to-target offset together, so no drawing of the tool is
// needed, only rotation of the tool about two different axes (a pivot and a spin do). A rotation error of the
// result and the translation error it induces cancel at the distance the tool was shown at: show it where the
// drill will work (about 600 mm from the headset). The result is holo_from_pv = holo_from_ir * ir_from_pv: the pv
// and the IR sensor then agree, whatever the sensor's own error in the headset frame.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "geometry/pose_covariance.h"
#include "geometry/rigid3.h"
#include "model/ir_target.h"
#include "model/marker.h"
#include "navigation/anchored_tracking.h"
#include "robot/hand_eye.h"
#include "sensors/frames.h"

namespace hipnav::tracking::ir {
struct IrTrackingResult;
}  // namespace hipnav::tracking::ir

namespace hipnav::navigation {

struct PvCalibrationOptions {
  double max_gap_s = 0.05;           // the IR frames around a pv frame at most this far apart (AHAT 45 Hz: 22 ms)
  double max_step_mm = 5.0;          // the target moved at most this between them: interpolation follows it (a tool
  double max_step_deg = 3.0;         // turned at 100 mm/s moves 2 mm between 45 Hz frames)
  double min_pair_spacing_s = 0.1;   // at most one pair per interval (neighbouring frames' errors are not independent)
  double max_reprojection_px = 1.0;  // a marker pose whose corners fit worse is not used
  double max_target_error_mm = 3.0;  // an IR pose whose predicted error (99 %, at the target) is larger is not used
  double tag_decimate = 1.0;         // AprilTag quad decimation (1: full resolution, the best corners)
  // Relative rotations of the tool smaller than this do not count for the axis spread: an IR pose's rotation is
  // good to about 0.5 deg, so a 2 deg turn's axis is known to 15 deg (a pure spin would pass as two axes).
  double axis_min_rotation_deg = 15.0;
  IrSensor sensor = IrSensor::tof;  // which headset sensor sees the target: the ToF, or the stereo pair (its left camera)
  void validate() const;             // throws InvalidInput
};

struct PvCalibrationPair {
  double t_s = 0;                    // the pv frame's device time
  geometry::Rigid3 ir_from_target;  // interpolated to t_s
  geometry::Rigid3 pv_from_marker;
};

struct PvCalibrationResult {
  geometry::Rigid3 ir_from_pv;
  geometry::Rigid3 holo_from_pv;     // holo_from_ir * ir_from_pv
  geometry::Rigid3 target_from_marker;  // the tool's offset, as the fit places it
  robot::HandEyeResult fit;          // residuals per pair in the target's frame
  std::vector<PvCalibrationPair> pairs;
  // ir_from_pv's error (1 sigma per axis) as predicted from the fit's residuals (measured at the tool): 2 x RMS /
  // sqrt(pairs), at least 0.2 mm and 0.05 deg, the translation's about the tool's mean position in the pv frame
  // (the fit trades rotation for translation there), relative to the IR sensor's field (sensorField()):
  // what a pv-tracked tool against an IR-tracked femur carries.
  geometry::CalibrationSigma predicted;
  double mean_distance_mm = 0;  // of the marker's mean position from the pv: where the calibration holds best
  int pv_frames = 0, markers_seen = 0, ir_frames = 0, targets_seen = 0;
};

// Collects a recording's IR sensor and pv frames (in any order), then calibrates.
class PvCalibrationCollector {
 public:
  // Throws InvalidInput for a marker without tags, a target the IR tracker refuses or bad options.
  PvCalibrationCollector(model::MarkerDefinition marker, model::IrTargetDefinition target, PvCalibrationOptions options = {});
  ~PvCalibrationCollector();
  PvCalibrationCollector(const PvCalibrationCollector&) = delete;
  PvCalibrationCollector& operator=(const PvCalibrationCollector&) = delete;

  // The IR sensor's frames (the one the options name; the other is refused).
  void addTof(const sensors::TofFrame& frame);
  void addStereo(const sensors::StereoIrFrame& frame);
  void addPv(const sensors::ColorFrame& frame);
  // The rig field the result is relative to: holo_from_tof or holo_from_stereo_left.
  const char* sensorField() const;
  // The pairs found so far (time order, spaced by min_pair_spacing_s).
  std::vector<PvCalibrationPair> pairs() const;
  // Throws InvalidInput with the reason: the marker or the target never seen, too few pairs, too little rotation.
  PvCalibrationResult calibrate(const geometry::Rigid3& holo_from_ir, const robot::HandEyeOptions& options = {}) const;

 private:
  void addTarget(std::int64_t device_time_ns, const tracking::ir::IrTrackingResult& result);
  struct Sample {
    std::int64_t device_time_ns;
    geometry::Rigid3 pose;
  };
  model::MarkerDefinition marker_;
  model::IrTargetDefinition target_;
  PvCalibrationOptions options_;
  struct Trackers;
  std::unique_ptr<Trackers> trackers_;
  std::vector<Sample> targets_;  // ir_from_target per IR frame where it was ok and good enough
  std::vector<Sample> markers_;  // pv_from_marker per pv frame
  int pv_frames_ = 0, ir_frames_ = 0;
};

}  // namespace hipnav::navigation
