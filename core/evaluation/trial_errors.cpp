// Per-trial errors: paired-point registration of the digitized fiducials, the hole in the model frame, the errors.
#include "evaluation/trial_errors.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include "base/error.h"
#include "geometry/paired_point.h"
#include "guidance/guidance.h"

namespace hipnav::evaluation {
namespace {

constexpr double kDegPerRad = 180.0 / 3.14159265358979323846;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

TrialErrors computeTrialErrors(const plan::Plan& plan, const plan::FemurAnatomy& anatomy, const DigitizedTrial& trial) {
  const std::string where = "trial '" + trial.id + "'";
  std::vector<Eigen::Vector3d> measured, model;
  std::vector<std::string> names;
  std::set<std::string> seen;
  for (const auto& [fiducial_name, point] : trial.fiducials_mm) {
    const std::string& name = fiducial_name;  // clang 14 (the fuzz build) cannot capture a structured binding
    if (!seen.insert(name).second) throw InvalidInput(where + ": fiducial " + name + " is given twice");
    const auto it = std::find_if(plan.fiducials.begin(), plan.fiducials.end(), [&](const auto& f) { return f.name == name; });
    if (it == plan.fiducials.end()) throw InvalidInput(where + ": the plan has no fiducial " + name);
    if (!point.allFinite()) throw InvalidInput(where + ": fiducial " + name + " is not finite");
    measured.push_back(point);
    model.push_back(it->position_mm);
    names.push_back(name);
  }
  if (measured.size() < 3)
    throw InvalidInput(where + ": " + std::to_string(measured.size()) + " fiducials, at least 3 are needed");
  if (!trial.entry_mm.allFinite() || !trial.along_mm.allFinite() || (trial.along_mm - trial.entry_mm).norm() < 1.0)
    throw InvalidInput(where + ": the hole's entry and second point must be finite and at least 1 mm apart");
  geometry::PairedPointResult registration;
  try {
    registration = geometry::registerPairedPoints(measured, model);
  } catch (const InvalidInput& e) {
    throw InvalidInput(where + ": " + e.what());
  }
  TrialErrors r;
  r.id = trial.id;
  r.model_from_digitizer = registration.fixed_from_moving;
  r.fre_mm = registration.fre_mm;
  for (size_t i = 0; i < names.size(); ++i) {
    std::vector<double> others;
    for (size_t j = 0; j < names.size(); ++j)
      if (j != i) others.push_back(registration.residuals_mm[j]);
    const double residual = registration.residuals_mm[i];
    r.residuals.push_back({names[i], residual, residual > 1.0 && residual > 3 * median(others)});
  }
  r.entry_mm = r.model_from_digitizer * trial.entry_mm;
  r.direction = r.model_from_digitizer.rotate(trial.along_mm - trial.entry_mm).normalized();
  // The same errors the guidance shows, from a drill pose at the measured hole.
  const guidance::GuidanceTarget target = guidance::targetFromPlan(plan);
  const Eigen::Vector3d d = target.direction;
  r.position_error_mm = (r.entry_mm - target.entry_mm).norm();
  r.direction_error_deg = std::atan2(r.direction.cross(d).norm(), r.direction.dot(d)) * kDegPerRad;
  r.entry_offset_mm = {(r.entry_mm - target.entry_mm).dot(target.u), (r.entry_mm - target.entry_mm).dot(target.v)};
  r.inclination_error_deg = anatomy.inclinationDeg(r.direction) - anatomy.inclinationDeg(plan.direction);
  // Without the distal femur there is no version to err in: NaN, stored as NULL and left out of the statistics.
  r.version_error_deg = anatomy.has_condyles ? anatomy.versionDeg(r.direction) - anatomy.versionDeg(plan.direction)
                                             : std::numeric_limits<double>::quiet_NaN();
  r.within_guidance = r.position_error_mm < plan.position_threshold_mm && r.direction_error_deg < plan.angle_threshold_deg;
  r.acceptable = r.position_error_mm <= kAcceptablePositionMm && r.direction_error_deg <= kAcceptableAngleDeg;
  return r;
}

}  // namespace hipnav::evaluation
