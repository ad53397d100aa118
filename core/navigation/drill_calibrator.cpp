// The drill's pivot and axis fit with its refusals, and the in-session procedure around it.
#include "navigation/drill_calibrator.h"

#include <iomanip>
#include <sstream>

#include "base/error.h"

namespace hipnav::navigation {

DrillCalibrationFit fitDrillCalibration(const std::string& marker, const MarkerGeometry& geometry,
                                        const std::vector<geometry::Rigid3>& pivot_poses,
                                        const std::vector<geometry::Rigid3>& spin_poses, const DrillFitLimits& limits) {
  auto refuse = [](const std::string& why) { throw InvalidInput("the drill calibration is refused: " + why); };
  if (pivot_poses.size() < static_cast<std::size_t>(limits.min_pivot_poses))
    refuse("the marker was tracked in " + std::to_string(pivot_poses.size()) + " poses with the tip in the divot, " +
           std::to_string(limits.min_pivot_poses) + " needed (pivot in view of the tracker)");
  if (spin_poses.size() < static_cast<std::size_t>(limits.min_spin_poses))
    refuse("the marker was tracked in " + std::to_string(spin_poses.size()) + " poses while spinning, " +
           std::to_string(limits.min_spin_poses) + " needed (spin the drill about its bit after 'spin')");
  DrillCalibrationFit fit;
  geometry::PivotCalibrationOptions pivot_options;
  pivot_options.min_poses = limits.min_pivot_poses;
  pivot_options.min_rotation_deg = limits.min_pivot_rotation_deg;
  pivot_options.outlier_factor = 3;  // a wrong marker pose now and then must not pull the tip
  try {
    fit.pivot = geometry::calibratePivot(pivot_poses, pivot_options);
    fit.axis = geometry::calibrateAxis(spin_poses, fit.pivot.tip_in_marker_mm);
  } catch (const InvalidInput& e) {
    refuse(e.what());
  }
  auto fixed2 = [](double value) {
    std::ostringstream out;
    out << std::fixed << std::setprecision(2) << value;
    return out.str();
  };
  if (fit.pivot.rms_mm > limits.max_pivot_rms_mm)
    refuse("the pivot's residual is " + fixed2(fit.pivot.rms_mm) + " mm RMS, above " + fixed2(limits.max_pivot_rms_mm) +
           " mm (the tip slid in the divot, or the marker was tracked badly)");
  if (fit.axis.off_axis_rms_deg > limits.max_axis_off_rms_deg)
    refuse("the spin's axis wobbled " + fixed2(fit.axis.off_axis_rms_deg) + " deg RMS, above " +
           fixed2(limits.max_axis_off_rms_deg) + " deg (keep the bit in the divot and turn about it)");
  DrillCalibration& c = fit.calibration;
  c.marker = marker;
  c.marker_geometry = geometry;
  c.marker_from_drill = fit.axis.marker_from_tool;
  c.pivot_rms_mm = fit.pivot.rms_mm;
  c.axis_off_rms_deg = fit.axis.off_axis_rms_deg;
  c.spin_deg = fit.axis.spin_deg;
  c.pivot_poses = fit.pivot.poses;
  c.spin_poses = static_cast<int>(spin_poses.size());
  std::ostringstream summary;
  summary << std::fixed << std::setprecision(2) << "drill calibrated on '" << marker << "': pivot " << fit.pivot.poses
          << " poses, " << std::setprecision(1) << fit.pivot.rotation_spread_deg << " deg swing, RMS " << std::setprecision(2)
          << fit.pivot.rms_mm << " mm (" << fit.pivot.rejected << " dropped); spin " << spin_poses.size() << " poses, "
          << std::setprecision(1) << fit.axis.spin_deg << " deg, off-axis RMS " << std::setprecision(2) << fit.axis.off_axis_rms_deg
          << " deg; predicted error " << c.tipSigmaMm() << " mm at the tip, " << c.axisSigmaDeg() << " deg on the axis (1 sigma)";
  fit.summary = summary.str();
  return fit;
}

DrillCalibrator::DrillCalibrator(std::string marker, MarkerGeometry geometry, DrillFitLimits limits)
    : marker_(std::move(marker)), geometry_(std::move(geometry)), limits_(limits) {}

std::string DrillCalibrator::pivot() {
  pivot_poses_.clear();
  spin_poses_.clear();
  phase_ = Phase::pivot;
  return "drill calibration: pivoting (the tip in the divot, swing the drill about it; then 'spin')";
}

std::string DrillCalibrator::spin(bool& accepted) {
  accepted = phase_ != Phase::idle;
  if (!accepted) return "spin refused: say 'pivot' first, with the drill's tip in the divot";
  phase_ = Phase::spin;
  return "drill calibration: spinning (turn the drill about its bit, the tip still in the divot; then 'calibrated'; " +
         std::to_string(pivot_poses_.size()) + " pivot poses so far)";
}

std::optional<DrillCalibrationFit> DrillCalibrator::calibrated(std::string& message) {
  if (phase_ == Phase::idle) {
    message = "calibrated refused: no drill calibration under way (say 'pivot', then 'spin')";
    return std::nullopt;
  }
  phase_ = Phase::idle;
  try {
    DrillCalibrationFit fit = fitDrillCalibration(marker_, geometry_, pivot_poses_, spin_poses_, limits_);
    fit.calibration.recording = "session";
    message = fit.summary;
    return fit;
  } catch (const InvalidInput& e) {
    message = std::string("calibrated refused: ") + e.what() + "; say 'pivot' to start again";
    return std::nullopt;
  }
}

void DrillCalibrator::add(const geometry::Rigid3& tracker_from_marker) {
  if (phase_ == Phase::idle) return;
  pivot_poses_.push_back(tracker_from_marker);  // the tip rests in the divot in both phases
  if (phase_ == Phase::spin) spin_poses_.push_back(tracker_from_marker);
}

}  // namespace hipnav::navigation
