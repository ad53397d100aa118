// Continuous markerless tracking of the femur in the robot-held depth camera: each frame warm-starts ICP from the
// last pose; a frame whose fit is poor (fitness or RMS outside bounds) or whose pose jumps implausibly marks the
// track lost, and the tracker falls back to global registration by itself on the frames that follow.
//
//   reinitialising --(global registration succeeds)--> tracking --(bad fit or jump)--> lost --> reinitialising
#pragma once

#include <memory>
#include <optional>
#include <string>

#include "registration/global_registration.h"
#include "registration/obstacles.h"
#include "registration/roi.h"

namespace hipnav::registration {

enum class TrackingState { reinitialising, tracking, lost };
const char* trackingStateName(TrackingState s);

// A warm start is close: correspondences from 5 mm, so a hand beside the bone does not pull the first steps.
inline IcpOptions warmStartIcp() {
  IcpOptions o;
  o.max_correspondence_mm = 5.0;
  return o;
}

struct TrackerOptions {
  int stride = 2;                 // ROI pixels used by tracking (global registration voxelises them anyway)
  double min_fitness = 0.6;       // of the ROI's points off the table
  double max_rmse_mm = 1.5;
  double max_jump_mm = 5;         // between consecutive frames (150 mm/s at 30 Hz): more is a wrong match, not motion
  double max_jump_deg = 3;
  int min_points = 200;
  bool detect_obstacles = true;
  double max_occluded_to_initialise = 0.3;  // global registration is accepted only on a clear view
  IcpOptions icp = warmStartIcp();
  GlobalOptions global;
  ObstacleOptions obstacles;
  void validate() const;          // throws InvalidInput
};

struct TrackingResult {
  TrackingState state = TrackingState::reinitialising;
  bool pose_valid = false;        // cam_from_femur is this frame's, fresh and of good fit
  geometry::Rigid3 cam_from_femur;
  geometry::PoseCovariance covariance = geometry::PoseCovariance::Identity() * 1e6;  // of cam_from_femur
  double fitness = 0, rmse_mm = 0;
  int iterations = 0;
  std::string termination;        // ICP's
  bool global_run = false;        // this frame ran the global registration
  int roi_points = 0;
  std::string reason;             // why the pose is not valid
  std::optional<ObstacleReport> obstacles;  // in the cone to this frame's pose, or while lost to the last one seen
};

class FemurTracker {
 public:
  // Throws InvalidInput for bad options or ROI.
  FemurTracker(std::shared_ptr<const FemurModel> model, const RoiSphere& roi, const TrackerOptions& options = {});
  // Never throws for bad frames: a malformed frame is a result without a valid pose and its reason.
  TrackingResult update(const sensors::DepthFrame& frame);
  void setRoi(const RoiSphere& roi);  // restarts from global registration
  // The camera moved by cam_now_from_cam_before since the last frame (a robot-held camera: the arm's forward
  // kinematics and the hand-eye calibration). The warm start, the last known pose, the table plane and the region
  // of interest move with it, so tracking goes on through the motion instead of seeing the femur jump or leave.
  void cameraMoved(const geometry::Rigid3& cam_now_from_cam_before);
  const RoiSphere& roi() const { return roi_; }  // in the camera's frame now
  TrackingState state() const { return state_; }

 private:
  std::shared_ptr<const FemurModel> model_;
  RoiSphere roi_;
  TrackerOptions options_;
  TrackingState state_ = TrackingState::reinitialising;
  std::optional<geometry::Rigid3> last_;        // the pose to warm-start from (none while lost)
  std::optional<geometry::Rigid3> last_known_;  // the last valid pose, for the obstacle cone while lost
  std::optional<Plane> table_;
};

}  // namespace hipnav::registration
