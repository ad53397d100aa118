// Axis calibration of a drill: spun about its bit, its marker turns about one axis; with the tip from pivot
// calibration this gives marker_from_tool (tip at the origin, the bit's axis +z, pointing from the marker side
// towards the tip and beyond, the drilling direction).
#pragma once

#include <vector>

#include "geometry/rigid3.h"

namespace hipnav::geometry {

struct AxisCalibrationResult {
  Eigen::Vector3d axis_in_marker = Eigen::Vector3d::UnitZ();  // unit
  Rigid3 marker_from_tool;          // tip at the origin, axis +z
  double spin_deg = 0;              // the largest rotation about the axis seen
  double off_axis_rms_deg = 0;      // RMS angle between each pose's axis (tracker frame) and their mean direction
};

// tracker_from_marker poses while the tool spins about its bit, the bit held still (its tip in a divot or not); tip from
// calibratePivot(). The axis sign is chosen to point from the marker's origin towards the tip. Throws InvalidInput
// for fewer than 3 poses, a spin under 30 degrees, or a tip on the marker's origin.
AxisCalibrationResult calibrateAxis(const std::vector<Rigid3>& tracker_from_marker, const Eigen::Vector3d& tip_in_marker_mm);

}  // namespace hipnav::geometry
