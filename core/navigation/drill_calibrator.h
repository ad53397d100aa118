// Drill calibration from the tracked poses of the drill's marker: pivoting the tip in a divot gives the tip in the
// marker frame, spinning the drill about its bit in the same divot gives the bit's axis. `hipnav-cli calibrate drill`
// fits a recording's windows; a live session fits what it collected between the operator's commands "pivot", "spin"
// and "calibrated" (the seed's stage 6, done in the session so that no file made for another drill is applied).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "geometry/axis_calibration.h"
#include "geometry/pivot_calibration.h"
#include "geometry/rigid3.h"
#include "navigation/calibration.h"

namespace hipnav::navigation {

struct DrillFitLimits {
  int min_pivot_poses = 20;
  int min_spin_poses = 10;
  double min_pivot_rotation_deg = 15;  // the tip is undetermined along the axis of a pivot that barely turns
  double max_pivot_rms_mm = 2.5;       // above: the tip slid in the divot or the marker was tracked badly (the pv
                                       // camera's cube poses alone leave 1-1.5 mm)
  double max_axis_off_rms_deg = 2.0;   // above: the bit wobbled in the divot while it spun
};

struct DrillCalibrationFit {
  DrillCalibration calibration;
  geometry::PivotCalibrationResult pivot;
  geometry::AxisCalibrationResult axis;
  std::string summary;  // one line: poses, residuals and the predicted errors
};

// tracker_from_marker poses: pivot_poses while the tip rests in the divot (the spin's included), spin_poses while it
// spins. Throws InvalidInput with the reason for data that cannot calibrate: too few poses, too little rotation or
// spin, residuals above the limits.
DrillCalibrationFit fitDrillCalibration(const std::string& marker, const MarkerGeometry& geometry,
                                        const std::vector<geometry::Rigid3>& pivot_poses,
                                        const std::vector<geometry::Rigid3>& spin_poses, const DrillFitLimits& limits = {});

// The in-session procedure: "pivot" starts collecting (and forgets an earlier attempt), "spin" collects the spin from
// then on, "calibrated" fits. Each returns the operator's reply; the fit, when it succeeded, is taken by the caller.
class DrillCalibrator {
 public:
  enum class Phase { idle, pivot, spin };
  DrillCalibrator(std::string marker, MarkerGeometry geometry, DrillFitLimits limits = {});

  Phase phase() const { return phase_; }
  std::string pivot();
  std::string spin(bool& accepted);
  // The fit (nothing and the reason in `message` when refused); back to idle either way.
  std::optional<DrillCalibrationFit> calibrated(std::string& message);
  // A fresh pose of the marker in a frame fixed in the room (the headset's anchor), while collecting.
  void add(const geometry::Rigid3& tracker_from_marker);
  std::size_t pivotPoses() const { return pivot_poses_.size(); }
  std::size_t spinPoses() const { return spin_poses_.size(); }

 private:
  std::string marker_;
  MarkerGeometry geometry_;
  DrillFitLimits limits_;
  Phase phase_ = Phase::idle;
  std::vector<geometry::Rigid3> pivot_poses_, spin_poses_;
};

}  // namespace hipnav::navigation
