// Accuracy of an IR tracker against ground truth (simulator recordings): the seed's displacement measure and the
// absolute pose error. For evaluation only: trackers never see the truth.
#pragma once

#include <cstdint>
#include <vector>

#include "geometry/rigid3.h"

namespace hipnav::tracking::ir {

struct MeasuredPose {
  std::uint64_t frame = 0;
  bool ok = false;
  geometry::Rigid3 sensor_from_target;
};

struct TruePose {
  std::uint64_t frame = 0;
  geometry::Rigid3 sensor_from_target;
  int hexapod_move = -1;  // index of the last completed move (-1: before the first)
  bool settled = true;    // the hexapod is still
};

struct ErrorStats {
  double mean = 0, sd = 0, max = 0;
  int n = 0;
};
ErrorStats errorStats(const std::vector<double>& errors);

struct IrEvaluation {
  // Per hexapod move, as the seed measured it: the length of the displacement of the target's origin between the
  // settled positions before and after the move, minus the true length (absolute value). Each settled position is
  // the mean over that dwell's tracked frames.
  ErrorStats displacement_mm;
  ErrorStats translation_mm;  // per tracked frame: |measured - true| origin
  ErrorStats rotation_deg;    // per tracked frame: angle of measured * inverse(true)
  int frames = 0;             // frames with truth
  int tracked = 0;            // of which the tracker said ok
  double detectionRate() const { return frames ? static_cast<double>(tracked) / frames : 0; }
};

// Frames are matched by number; measured frames without truth are ignored.
IrEvaluation evaluateIrTracking(const std::vector<MeasuredPose>& measured, const std::vector<TruePose>& truth);

}  // namespace hipnav::tracking::ir
