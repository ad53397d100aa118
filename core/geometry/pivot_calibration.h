// Pivot calibration of a tracked tool: its tip rests in a divot while the marker is swung around it; the tip's
// offset in the marker frame and the divot's position in the tracker frame follow by least squares over all poses
// (the algebraic one-step method: R_i * tip + t_i = pivot for every pose i).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "geometry/rigid3.h"

namespace hipnav::geometry {

struct PivotCalibrationOptions {
  int min_poses = 10;
  double min_rotation_deg = 15;  // the largest angle between any pose and the mean orientation must exceed this
  // Turning about one line only (a spin about the tool's own axis) leaves the tip undetermined along that line: the
  // orientations' RMS spread about their second principal axis must exceed this.
  double min_second_axis_deg = 4;
  // > 0: poses whose residual exceeds this many times the median residual (and 0.5 mm) are dropped and the fit is
  // repeated once on the rest (a tracker's occasional wrong pose); 0: every pose counts.
  double outlier_factor = 0;
  void validate() const;         // throws InvalidInput
};

struct PivotCalibrationResult {
  Eigen::Vector3d tip_in_marker_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d pivot_in_tracker_mm = Eigen::Vector3d::Zero();
  double rms_mm = 0;          // RMS of |R_i * tip + t_i - pivot|
  double max_residual_mm = 0;
  double rotation_spread_deg = 0;  // the largest angle from the mean orientation
  double second_axis_spread_deg = 0;  // RMS about the second principal axis of the orientations' spread
  int poses = 0;               // used in the final fit
  int rejected = 0;            // dropped as outliers
};

// tracker_from_marker poses. Throws InvalidInput for too few poses, too little rotation or rotation about one line
// only (the tip would be undetermined along it), or non-finite poses.
PivotCalibrationResult calibratePivot(const std::vector<Rigid3>& tracker_from_marker, const PivotCalibrationOptions& options = {});

}  // namespace hipnav::geometry
