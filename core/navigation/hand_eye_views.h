// Hand-eye calibration from what the robot-held camera sees: the arm holds the camera still at several views of a
// tag board (marker1) while the colour camera detects it; each view pairs the flange pose with the board's pose
// in the camera (through the rig's cam_from_cam_rgb), and the pairs give ee_from_cam (robot/hand_eye.h). The
// views are found in the recording by the arm being still, not by any timing agreed beforehand.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "geometry/pose_covariance.h"
#include "geometry/rigid3.h"
#include "model/marker.h"
#include "robot/hand_eye.h"
#include "sensors/frames.h"

namespace hipnav::navigation {

struct HandEyeViewOptions {
  double still_window_s = 0.3;     // the flange moved less than the limits below over +-this about a frame
  double still_mm = 0.05;
  double still_deg = 0.02;
  int min_frames_per_view = 3;     // colour frames with the board in one still view
  double max_reprojection_px = 1.0;  // a board pose whose corners fit worse is not used
  double tag_decimate = 1.0;       // AprilTag quad decimation (1: full resolution, the best corners)
  void validate() const;           // throws InvalidInput
};

struct HandEyeView {
  double t_s = 0;                  // the first frame of the view (device clock)
  int frames = 0;
  geometry::Rigid3 base_from_ee;   // the flange, mean over the view's frames
  geometry::Rigid3 cam_rgb_from_marker;  // the board in the colour camera, mean over the frames
  double reprojection_px = 0;      // the worst frame's RMS
  double end_s = 0;                // the last frame of the view
};

struct HandEyeViewResult {
  std::vector<HandEyeView> views;
  robot::HandEyeResult calibration;
  // The calibration's error (1 sigma) as predicted: the fit's residuals over its views (2 x RMS / sqrt(views), at
  // least 0.2 mm and 0.05 degrees), combined with the error of the rig's cam_from_cam_rgb through which every
  // board pose passed (the fit cannot see it: it moves ee_from_cam as a whole).
  geometry::CalibrationSigma predicted;
  // The fit's part alone: the error of the colour camera on the flange (ee_from_cam * cam_from_cam_rgb), which is
  // what the views measured; a board located through the same colour camera has only this error from the mount.
  geometry::CalibrationSigma colour_chain;
  int color_frames = 0, boards_seen = 0, still_frames = 0;
};

// A board fixed in the robot's base frame (marker2 on the base) located from the camera's still views of it:
// base_from_marker = base_from_ee * ee_from_cam * cam_from_cam_rgb * cam_rgb_from_marker, averaged over the views.
struct BoardOnTheBase {
  geometry::Rigid3 base_from_marker;
  int views = 0;
  double spread_mm = 0, spread_deg = 0;  // RMS of the views about their mean
  double distance_mm = 0;                // camera to board, mean
  // 1 sigma per axis: the views' spread over sqrt(views), and in full the error of the colour camera's mount
  // (common to every view), its rotation acting over the camera's distance to the board.
  geometry::CalibrationSigma predicted;
};
// `colour_chain_sigma`: the error of ee_from_cam * cam_from_cam_rgb (HandEyeViewResult::colour_chain for a
// hand-eye calibrated from the colour camera's views; otherwise its error and cam_from_cam_rgb's combined).
// Throws InvalidInput with the reason: fewer than min_views, or views that disagree beyond max_spread (the board
// moved, or the hand-eye calibration is not this mount's).
BoardOnTheBase locateBoardOnTheBase(const std::vector<HandEyeView>& views, const geometry::Rigid3& ee_from_cam,
                                    const geometry::Rigid3& cam_from_cam_rgb, const geometry::CalibrationSigma& colour_chain_sigma,
                                    int min_views = 3, double max_spread_mm = 2.0, double max_spread_deg = 1.0);

// Collects a recording's robot states and colour frames (in any order), then calibrates.
class HandEyeViewCollector {
 public:
  HandEyeViewCollector(model::MarkerDefinition board, HandEyeViewOptions options = {});
  ~HandEyeViewCollector();
  void addRobot(const sensors::RobotState& state);
  void addColor(const sensors::ColorFrame& frame);
  // The views and the calibration; throws InvalidInput with the reason when they cannot calibrate (too few views,
  // too little rotation between them).
  HandEyeViewResult calibrate(const geometry::Rigid3& cam_from_cam_rgb, const geometry::CalibrationSigma& cam_rgb_sigma,
                              const robot::HandEyeOptions& options = {}) const;
  // The still views found so far (each with enough frames that saw the board).
  std::vector<HandEyeView> views() const;
  int colorFrames() const { return color_frames_; }
  int boardsSeen() const { return static_cast<int>(detections_.size()); }

 private:
  struct Detection {
    std::int64_t device_time_ns;
    geometry::Rigid3 cam_rgb_from_marker;
    double reprojection_px;
  };
  model::MarkerDefinition board_;
  HandEyeViewOptions options_;
  struct Detector;
  std::unique_ptr<Detector> detector_;
  std::vector<std::pair<std::int64_t, geometry::Rigid3>> flange_;  // device time, base_from_ee
  std::vector<Detection> detections_;
  int color_frames_ = 0;
};

}  // namespace hipnav::navigation
