// The headset's photo-video camera refined against its IR depth sensor (ToF) from a tool carrying both an AprilTag
// marker (seen by the pv) and an IR sphere target (seen by the ToF), moved slowly in view of both: the drill with
// its cube and a drill target, or any such tool. The factory's pv extrinsics are a few mm and tenths of a degree
// off the ToF's (hl2ss users fix their PV calibration by hand: `pv_fix_calibration`, docs/notes/hl2ss-protocol.md),
// enough to push a cube drill's pose against an IR-tracked femur out of the plan's budget.
//
// Each pv frame that sees the marker pairs with the target's pose interpolated to the frame's instant from the two
// ToF frames around it. For every pair ir_from_tof_i * tof_from_pv * pv_from_marker_i = ir_from_marker, the hand-eye
// equation (robot/hand_eye.h, base_from_ee = ir_from_tof_i, cam_from_marker = pv_from_marker_i): its solver gives
// tof_from_pv and the tool's marker-to-target offset together, so no drawing of the tool is needed, only rotation
// of the tool about two different axes (a pivot and a spin do). The result is holo_from_pv = holo_from_tof *
// tof_from_pv: the pv and the ToF then agree, whatever the ToF's own error in the headset frame.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "geometry/pose_covariance.h"
#include "geometry/rigid3.h"
#include "model/ir_target.h"
#include "model/marker.h"
#include "robot/hand_eye.h"
#include "sensors/frames.h"

namespace hipnav::navigation {

struct PvCalibrationOptions {
  double max_gap_s = 0.05;           // the ToF frames around a pv frame at most this far apart (45 Hz: 22 ms)
  double max_step_mm = 5.0;          // the target moved at most this between them: interpolation follows it (a tool
  double max_step_deg = 3.0;         // turned at 100 mm/s moves 2 mm between 45 Hz frames)
  double min_pair_spacing_s = 0.1;   // at most one pair per interval (neighbouring frames' errors are not independent)
  double max_reprojection_px = 1.0;  // a marker pose whose corners fit worse is not used
  double max_target_error_mm = 3.0;  // a ToF pose whose predicted error (99 %, at the target) is larger is not used
  double tag_decimate = 1.0;         // AprilTag quad decimation (1: full resolution, the best corners)
  void validate() const;             // throws InvalidInput
};

struct PvCalibrationPair {
  double t_s = 0;                    // the pv frame's device time
  geometry::Rigid3 tof_from_target;  // interpolated to t_s
  geometry::Rigid3 pv_from_marker;
};

struct PvCalibrationResult {
  geometry::Rigid3 tof_from_pv;
  geometry::Rigid3 holo_from_pv;     // holo_from_tof * tof_from_pv
  geometry::Rigid3 target_from_marker;  // the tool's offset, as the fit places it
  robot::HandEyeResult fit;          // residuals per pair in the target's frame
  std::vector<PvCalibrationPair> pairs;
  // tof_from_pv's error (1 sigma per axis) as predicted from the fit's residuals: 2 x RMS / sqrt(pairs), at least
  // 0.2 mm and 0.05 deg. Relative to the ToF: what a pv-tracked tool against a ToF-tracked femur carries.
  geometry::CalibrationSigma predicted;
  int pv_frames = 0, markers_seen = 0, tof_frames = 0, targets_seen = 0;
};

// Collects a recording's ToF and pv frames (in any order), then calibrates.
class PvCalibrationCollector {
 public:
  // Throws InvalidInput for a marker without tags, a target the ToF tracker refuses or bad options.
  PvCalibrationCollector(model::MarkerDefinition marker, model::IrTargetDefinition target, PvCalibrationOptions options = {});
  ~PvCalibrationCollector();
  PvCalibrationCollector(const PvCalibrationCollector&) = delete;
  PvCalibrationCollector& operator=(const PvCalibrationCollector&) = delete;

  void addTof(const sensors::TofFrame& frame);
  void addPv(const sensors::ColorFrame& frame);
  // The pairs found so far (time order, spaced by min_pair_spacing_s).
  std::vector<PvCalibrationPair> pairs() const;
  // Throws InvalidInput with the reason: the marker or the target never seen, too few pairs, too little rotation.
  PvCalibrationResult calibrate(const geometry::Rigid3& holo_from_tof, const robot::HandEyeOptions& options = {}) const;

 private:
  struct Sample {
    std::int64_t device_time_ns;
    geometry::Rigid3 pose;
  };
  model::MarkerDefinition marker_;
  model::IrTargetDefinition target_;
  PvCalibrationOptions options_;
  struct Trackers;
  std::unique_ptr<Trackers> trackers_;
  std::vector<Sample> targets_;  // tof_from_target per ToF frame where it was ok and good enough
  std::vector<Sample> markers_;  // pv_from_marker per pv frame
  int pv_frames_ = 0, tof_frames_ = 0;
};

}  // namespace hipnav::navigation
