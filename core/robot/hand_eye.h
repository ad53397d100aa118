// Hand-eye calibration of the robot-held camera, ee_from_cam, from pairs of flange poses (base_from_ee) and the
// camera's poses of a fixed marker (cam_from_marker): base_from_marker = base_from_ee_i * ee_from_cam *
// cam_from_marker_i for every pair (AX = XB). OpenCV's closed-form methods, the best by residual, then a joint
// nonlinear least-squares refinement of ee_from_cam and base_from_marker.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "geometry/rigid3.h"
#include "robot/arm_model.h"

namespace hipnav::robot {

struct HandEyePair {
  geometry::Rigid3 base_from_ee;
  geometry::Rigid3 cam_from_marker;
};

enum class HandEyeMethod { best, tsai, park, horaud, andreff, daniilidis };
const char* handEyeMethodName(HandEyeMethod method);
// Throws InvalidInput for an unknown name.
HandEyeMethod handEyeMethodFromName(const std::string& name);

struct HandEyeOptions {
  HandEyeMethod method = HandEyeMethod::best;  // best: every closed-form method, the smallest residual wins
  bool refine = true;                          // joint Gauss-Newton on ee_from_cam and base_from_marker
  int min_pairs = 5;
  // The flange must turn: the largest rotation between two flange poses must reach this, and the axes of the
  // relative rotations must differ by at least min_axis_spread_rad (one axis leaves the offset along it unknown).
  double min_rotation_spread_rad = 10.0 * 3.14159265358979323846 / 180;
  double min_axis_spread_rad = 10.0 * 3.14159265358979323846 / 180;
  // Only relative rotations at least this large count for the axis spread: a small rotation's axis is as noisy as
  // the poses' rotations divided by its angle (a robot's encoders: 2 deg is plenty; a tracked tool's poses need more).
  double axis_min_rotation_rad = 2.0 * 3.14159265358979323846 / 180;
  double rotation_scale_mm = 150;              // in the refinement 1 rad weighs this many mm (0.5 mm ~ 0.2 deg)
  void validate() const;                       // throws InvalidInput
};

struct HandEyeMethodSummary {
  HandEyeMethod method = HandEyeMethod::tsai;
  bool ok = false;                 // OpenCV gave a finite rigid result
  double rms_mm = 0;
  double rms_rad = 0;
};

struct HandEyeResult {
  geometry::Rigid3 ee_from_cam;
  geometry::Rigid3 base_from_marker;     // the marker, as the calibration places it
  HandEyeMethod method = HandEyeMethod::tsai;  // the closed-form start
  bool refined = false;
  // Residuals: per pair, base_from_ee_i * ee_from_cam * cam_from_marker_i against base_from_marker.
  std::vector<double> residual_mm;
  std::vector<double> residual_rad;
  double rms_mm = 0, max_mm = 0;
  double rms_rad = 0, max_rad = 0;
  double rotation_spread_rad = 0;
  double axis_spread_rad = 0;
  int pairs = 0;
  int refine_iterations = 0;
  std::vector<HandEyeMethodSummary> methods;  // the closed-form methods tried
};

// The motion in the flange poses: the largest rotation between two of them, and the largest angle (folded into
// [0, pi/2]) between the axes of relative rotations larger than axis_min_rotation_rad.
struct MotionSpread {
  double rotation_rad = 0;
  double axis_rad = 0;
};
MotionSpread motionSpread(const std::vector<HandEyePair>& pairs, double axis_min_rotation_rad = 2.0 * 3.14159265358979323846 / 180);

// Throws InvalidInput for bad options, too few pairs, or degenerate motion (the message says how much rotation
// there was and how much is needed).
HandEyeResult calibrateHandEye(const std::vector<HandEyePair>& pairs, const HandEyeOptions& options = {});

// Simulated calibration data: the arm moves the camera to look at a fixed marker from many directions. The
// defaults are a good calibration run: 30 views, tilted up to 50 deg and rolled up to +-120 deg (the rotation of
// ee_from_cam is only as good as the rotation diversity, and its translation only as good as that rotation times
// the 350 mm lever arm to the marker).
struct HandEyeSimulationOptions {
  int pairs = 30;
  std::uint64_t seed = 1;
  geometry::Rigid3 ee_from_cam = geometry::Rigid3::fromAxisAngle({0, 0, 0.3}, {0, 65, 90});  // the truth
  geometry::Rigid3 base_from_marker = geometry::Rigid3::translation({650, 0, 150});           // marker facing up
  double distance_mm = 350;           // camera to marker, varied by +-distance_jitter_mm
  double distance_jitter_mm = 80;
  double view_cone_rad = 50.0 * 3.14159265358979323846 / 180;  // view directions within this of the marker's +z
  double roll_rad = 120.0 * 3.14159265358979323846 / 180;      // camera roll about its axis within +-this
  // Gaussian noise, per axis (mm; rotation vector components in rad), on the camera's marker pose (the
  // measurement) and on the flange pose (the arm's own small error).
  double marker_noise_mm = 0.5;
  double marker_noise_rad = 0.2 * 3.14159265358979323846 / 180;
  double flange_noise_mm = 0.1;
  double flange_noise_rad = 0.02 * 3.14159265358979323846 / 180;
  void validate() const;  // throws InvalidInput
};

struct HandEyeSimulation {
  std::vector<HandEyePair> pairs;
  std::vector<JointVector> joints_rad;   // the arm configuration of each pair
  geometry::Rigid3 ee_from_cam;          // truth
  geometry::Rigid3 base_from_marker;     // truth
};

// Throws InvalidInput for bad options or when the arm cannot reach enough views (the marker out of reach).
HandEyeSimulation simulateHandEyePairs(const ArmModel& arm, const HandEyeSimulationOptions& options = {});

}  // namespace hipnav::robot
