// Global registration of the femur without an initial pose: FPFH correspondences between the ROI's points and the
// model, a prerejective sample consensus (after PCL's SampleConsensusPrerejective, with a clock) for coarse poses,
// each refined by point-to-plane ICP. The dominant plane in the ROI (the table the phantom lies on) is removed first.
//
// Success test (documented in docs/registration.md): after refinement, at least `min_fitness` of the scene points
// (table removed) lie within the final correspondence distance of the model's camera-facing surface, with a
// point-to-plane RMS of at most `max_rmse_mm`; the pose puts no bone where the camera sees through it nor inside
// the table; the inliers constrain all six degrees of freedom (`min_constraint`; down to `min_constraint_if_unique`
// when no rival pose fits as well: a view of little more than the spherical head is ambiguous), and ICP did not run
// out of correspondences. Of the passing poses of the first rounds the best is taken, and replaced by a clearly
// better fit found about it.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "registration/femur_model.h"

namespace hipnav::registration {

// A plane n.x = d in the camera frame (n unit).
struct Plane {
  Eigen::Vector3f normal = Eigen::Vector3f::UnitZ();
  float d = 0;
  float distance(const Eigen::Vector3f& p) const { return std::abs(normal.dot(p) - d); }
};

struct GlobalOptions {
  int iterations_per_attempt = 20000; // samples of one round of the sample consensus
  int attempts = 12;                   // rounds at most: each refines and tests its best new hypothesis
  int min_rounds = 3;                  // rounds run before the best passing pose is taken (a slid pose may pass first)
  // Samples stop, and no round starts, when the slowest test so far and the search about the best pose would end
  // after this; a search about the best cut short refuses. 450 ms in optimised builds (the 500 ms on this
  // 2-core machine); debug and sanitizer builds run an order of magnitude slower, so there it is 20 s and they search
  // as the optimised build does.
#ifdef NDEBUG
  double time_budget_ms = 450;
#else
  double time_budget_ms = 20000;
#endif
  // The budget on this thread's CPU time instead of the wall clock: the same result however loaded the machine is
  // (lockstep sessions, offline tools, tests); a live session keeps the wall clock (the answer must come in time).
  bool budget_on_thread_cpu = false;
  int correspondence_randomness = 3;   // most similar model descriptors a sample picks from (1..16)
  double similarity = 0.9;             // edge-length similarity of the prerejection (0..1)
  double inlier_fraction = 0.5;        // of the scene points: a hypothesis explaining fewer is not one
  bool remove_dominant_plane = true;
  double plane_fit_mm = 1.5;            // RANSAC's inlier distance: a thin slab, or it cuts through the curved bone
  double plane_distance_mm = 4.0;       // points this close to the table are removed
  double min_plane_share = 0.1;        // a plane holding less of the ROI is not a table
  double min_fitness = 0.8;
  double max_rmse_mm = 1.5;
  double min_constraint = 0.03;        // IcpResult::constraint: below it the view may be ambiguous (the head alone) and
  double min_constraint_if_unique = 0.01;  // down to this a pose is taken only when no rival pose explains the view as well:
                                       //   ICP restarted from the pose turned about the scene's centroid (3 axes x +-15,
                                       //   30, 60 deg) must come back to it or fit worse; below it, always refused
  // Verification of a refined pose against what the camera sees (both are physical: a wrong pose fails them):
  double max_see_through = 0.02;       // share of the model's surface in view placed in front of a seen point by more than
  double see_through_margin_mm = 10;   //   this (the camera would see through the bone)
  double max_below_table = 0.01;       // share of the model's surface beyond the table plane by more than
  double below_table_margin_mm = 5;    //   this (the bone inside the table it lies on)
  unsigned seed = 1;
  IcpOptions refine;
  void validate() const;               // throws InvalidInput
};

struct GlobalResult {
  bool success = false;
  std::string reason;                  // why not, when not
  geometry::Rigid3 cam_from_femur;
  IcpResult refined;
  double coarse_fitness = 0;           // inlier share of the last hypothesis tested
  double see_through = 0;              // of the last pose verified (GlobalOptions::max_see_through)
  double below_table = 0;              // of the last pose verified (GlobalOptions::max_below_table)
  int attempts = 0;                    // rounds of the sample consensus run
  bool rival_searched = false;         // restarts about the best pose looked for a better or an as-good rival
  int scene_points = 0;                // after the downsampling and the plane's removal
  std::optional<Plane> table;          // the dominant plane removed, if any
  double time_ms = 0;
};

// Scene points in the camera frame (the ROI's). Never throws for bad data: too few points or no hypothesis is an
// unsuccessful result with its reason. Throws InvalidInput for bad options.
GlobalResult registerGlobally(const std::vector<Eigen::Vector3f>& scene_cam, const FemurModel& model, const GlobalOptions& options = {});

// The scene points farther than `distance_mm` from the plane.
std::vector<Eigen::Vector3f> withoutPlane(const std::vector<Eigen::Vector3f>& points, const Plane& plane, double distance_mm);

}  // namespace hipnav::registration
