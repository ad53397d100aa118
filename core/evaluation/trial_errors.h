// The errors of one drilled guide hole against its plan, as the seed study measured them: the hole and fiducials
// digitized on the phantom, the digitized fiducials registered onto the plan's (closed-form paired-point), the
// hole carried into the model frame and compared with the plan.
#pragma once

#include <Eigen/Core>
#include <string>
#include <utility>
#include <vector>

#include "geometry/rigid3.h"
#include "plan/femur_anatomy.h"
#include "plan/plan.h"

namespace hipnav::evaluation {

struct DigitizedTrial {
  std::string id;
  std::vector<std::pair<std::string, Eigen::Vector3d>> fiducials_mm;  // digitizer frame, named as in the plan
  Eigen::Vector3d entry_mm = Eigen::Vector3d::Zero();  // the hole's entry (digitizer frame)
  Eigen::Vector3d along_mm = Eigen::Vector3d::Zero();  // a second point on the hole's axis, deeper than the entry
};

struct FiducialResidual {
  std::string name;
  double residual_mm = 0;
  bool outlier = false;  // far above the others: more than 3 times their median and more than 1 mm
};

// Bands of the result: the guidance's thresholds (the plan's) and Audenaert et al.'s 'acceptable' (<= 4 mm, <= 4 deg).
constexpr double kAcceptablePositionMm = 4.0;
constexpr double kAcceptableAngleDeg = 4.0;

struct TrialErrors {
  std::string id;
  geometry::Rigid3 model_from_digitizer;
  double fre_mm = 0;
  std::vector<FiducialResidual> residuals;
  Eigen::Vector3d entry_mm = Eigen::Vector3d::Zero();    // the drilled hole in the model frame
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  // its drilling direction (model frame, unit)
  double position_error_mm = 0;      // entry to planned entry
  double direction_error_deg = 0;    // axis to planned direction
  double inclination_error_deg = 0;  // measured - planned: + is relative varus
  double version_error_deg = 0;      // measured - planned: + is more anteversion (NaN without the distal femur)
  Eigen::Vector2d entry_offset_mm = Eigen::Vector2d::Zero();  // entry error on the plan's bullseye axes (u, v)
  bool within_guidance = false;      // inside the plan's position and angle thresholds
  bool acceptable = false;           // inside 4 mm and 4 deg
};

// Throws InvalidInput naming the trial for a fiducial the plan does not have, a name given twice, fewer than 3
// fiducials, collinear ones, or an entry and second point closer than 1 mm.
TrialErrors computeTrialErrors(const plan::Plan& plan, const plan::FemurAnatomy& anatomy, const DigitizedTrial& trial);

}  // namespace hipnav::evaluation
