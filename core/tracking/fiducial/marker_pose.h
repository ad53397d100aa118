// Poses of AprilTag markers from their detected corners and the camera intrinsics: one tag by IPPE (both of its
// solutions kept: a small tag seen face-on can flip), a multi-tag marker (the drill's cube) by one fit over all
// its tags' corners.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "geometry/pose_covariance.h"
#include "geometry/rigid3.h"
#include "model/marker.h"
#include "sensors/frames.h"
#include "tracking/fiducial/apriltag_detector.h"

namespace hipnav::tracking::fiducial {

struct TagPose {
  geometry::Rigid3 cam_from_tag;
  double reprojection_px = 0;     // RMS over the 4 corners
  geometry::Rigid3 alternative;   // IPPE's other solution
  double alternative_reprojection_px = 0;
  // The two solutions reproject almost equally well: which one is right is a guess. Seen near face-on, the wrong
  // one can win by up to a quarter of a pixel of corner noise (measured on the simulator's 30 mm tags at 450 mm),
  // so the other must be 1.5 times as bad and 0.3 px worse.
  bool ambiguous() const { return alternative_reprojection_px < 1.5 * reprojection_px + 0.3; }
};

// Throws InvalidInput for a non-positive size or focal length.
TagPose estimateTagPose(const TagDetection& detection, double size_mm, const sensors::PinholeIntrinsics& intrinsics);

enum class MarkerStatus { ok, not_seen, ambiguous, bad_fit };
const char* markerStatusName(MarkerStatus status);

struct MarkerPoseOptions {
  double max_reprojection_px = 2.0;  // RMS above: bad_fit
  // The corners' noise (1 sigma per coordinate) for the pose's covariance: estimated from the residuals, never below
  // this floor (4 corners leave 2 degrees of freedom: their residual alone says little). The top of what the
  // simulator's rendered tags measure (0.1-0.2 px); a real camera's blur and rolling shutter show in the residuals.
  double corner_sigma_floor_px = 0.2;
  void validate() const;
};

struct MarkerPose {
  std::string marker;
  MarkerStatus status = MarkerStatus::not_seen;
  std::string reason;
  geometry::Rigid3 cam_from_marker;
  double reprojection_px = 0;  // RMS over every corner used
  // Of cam_from_marker (geometry/pose_covariance.h): the corners' noise through the projection's Jacobian.
  geometry::PoseCovariance covariance = geometry::PoseCovariance::Zero();
  std::vector<int> tags;       // the ids used
  // One tag: its other IPPE solution (cam_from_marker), for a tracker that can choose by continuity when the
  // status is ambiguous.
  std::optional<geometry::Rigid3> alternative;
  double alternative_reprojection_px = 0;
  geometry::PoseCovariance alternative_covariance = geometry::PoseCovariance::Zero();
};

// The marker's tags among the detections (other ids ignored; a detection with a bit corrected still counts). One
// tag: its IPPE pose (ambiguous when the two solutions tie); several: the solution of the best-fitting tag,
// refined by Levenberg-Marquardt over all corners. Lens distortion in the intrinsics is taken into account.
MarkerPose estimateMarkerPose(const std::vector<TagDetection>& detections, const model::MarkerDefinition& marker,
                              const sensors::PinholeIntrinsics& intrinsics, const MarkerPoseOptions& options = {});

}  // namespace hipnav::tracking::fiducial
