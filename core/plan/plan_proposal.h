// Guide-hole planning on the femur's anatomy: a proposal along the neck axis, adjustments by numbers, the
// clinical checks of any plan and the fiducials for the post-operative review.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "model/mesh.h"
#include "plan/femur_anatomy.h"
#include "plan/plan.h"

namespace hipnav::plan {

// Where the wire enters: through the lateral cortex, drilled medial-superior into the head (the neck-axis jig's
// way), or through the head's surface, drilled lateral-inferior along the neck (the resurfacing guide pin's way).
enum class Approach { lateral, head };
const char* approachName(Approach approach);

struct ProposalOptions {
  Approach approach = Approach::lateral;
  double inclination_offset_deg = 0;  // + is more varus (a smaller stem-shaft angle)
  double version_offset_deg = 0;      // + is more anteversion
  Eigen::Vector3d entry_offset_mm = Eigen::Vector3d::Zero();  // in the anatomical frame (x right, y anterior, z up)
  int fiducials = 10;                 // proposed for the review (0: none)
  std::uint64_t seed = 1;
  void validate() const;              // throws InvalidInput
};

// The hole against the neck, along its axis line, over the neck sections (1 mm apart, from 12 mm below to 12 mm
// above the narrowest section).
struct NeckClearance {
  bool inside = true;        // the axis passes inside every neck section
  double margin_mm = 0;      // the smallest distance from the axis line to the neck's surface (the notching
                             // margin; the wire's own radius is not subtracted)
  double diameter_mm = 0;    // equivalent diameter of the narrowest section square to the axis
};

struct PlanReport {
  double stem_shaft_angle_deg = 0;
  double inclination_deg = 0;
  double version_deg = 0;
  bool version_available = false;
  NeckClearance neck;
  double entry_distance_to_surface_mm = 0;
  double predicted_tre_mm = 0;  // at the entry, for the fiducials and `fle_mm` (0 without fiducials)
  double fle_mm = 0;
  std::vector<std::string> warnings;
};

constexpr double kVarusLimitDeg = 130.0;       // stem-shaft angle at or below: varus, a fracture risk
constexpr double kEntryOnSurfaceMm = 1.0;      // an entry further from the surface is not on it
constexpr double kDefaultDigitizerErrorMm = 0.23;  // MicroScribe (the seed study's digitizer)

NeckClearance neckClearance(const model::TriangleMesh& mesh, const FemurAnatomy& anatomy, const Eigen::Vector3d& entry_mm,
                            const Eigen::Vector3d& direction);

// The clinical checks: varus (stem-shaft angle <= 130 deg), an axis leaving the neck, an entry off the surface;
// and the predicted TRE at the entry for the plan's fiducials and `fle_mm`.
PlanReport checkPlan(const model::TriangleMesh& mesh, const FemurAnatomy& anatomy, const Plan& plan,
                     double fle_mm = kDefaultDigitizerErrorMm);

// A plan along the neck axis through the head centre (turned by the offsets about the head centre), its entry
// where the axis leaves the bone on the approach's side (then offset and put back on the surface), with
// `options.fiducials` well-spread fiducials. The plan's model fields are left for the caller. Throws InvalidInput
// when the axis does not leave the bone.
Plan proposePlan(const model::TriangleMesh& mesh, const FemurAnatomy& anatomy, const ProposalOptions& options);

// Up to `count` points on the surface spread as far apart as possible (farthest-point sampling), named F01...
// Over the whole model: on a phantom every point can be digitized; on a patient, choose reachable ones.
std::vector<Fiducial> proposeFiducials(const model::TriangleMesh& mesh, int count, std::uint64_t seed);

}  // namespace hipnav::plan
