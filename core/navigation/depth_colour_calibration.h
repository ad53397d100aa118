// The depth camera's colour camera against its depth sensor (cam_from_cam_rgb), from still views of a flat tag
// board: in each view the colour camera gives the board's plane (its tags' pose) and the depth image gives the same
// plane measured (a fit to the board's face). The normals give the rotation, the planes' offsets along them the
// translation: the plane-to-plane extrinsic calibration of Unnikrishnan & Hebert (CMU-RI-TR-05-09, 2005), as used
// for depth-to-colour registration (Herrera et al., "Joint depth and color camera calibration", PAMI 2012, take the
// same planes with the intrinsics as well; the intrinsics here are the device's).
#pragma once

#include <vector>

#include "geometry/pose_covariance.h"
#include "geometry/rigid3.h"
#include "model/marker.h"
#include "navigation/hand_eye_views.h"
#include "sensors/frames.h"

namespace hipnav::navigation {

struct DepthColourOptions {
  double margin_mm = 15;          // the board's face less this on every side (edges, and the published transform's error)
  double plane_band_mm = 15;      // points this far from the expected plane are not the board's
  int min_points = 500;           // depth points of the board's face in one view
  int min_views = 4;
  double min_normal_spread_deg = 5;   // the views' normals, RMS, in their least-spread direction: less does not fix
                                      // the rotation about them or the translation across
  double max_plane_rms_mm = 3.0;      // a view whose face is not flat is not the board (or the board is not seen)
  void validate() const;          // throws InvalidInput
};

struct DepthColourView {
  double t_s = 0;
  int depth_frames = 0, points = 0;
  Eigen::Vector3d normal_rgb, normal_depth;  // the board's face normal, towards the camera
  double offset_rgb_mm = 0, offset_depth_mm = 0;  // n . x on the face
  double plane_rms_mm = 0;                     // the depth points about their plane
};

struct DepthColourResult {
  geometry::Rigid3 cam_from_cam_rgb;
  std::vector<DepthColourView> views;
  double normal_rms_deg = 0;   // residuals: the depth normals against the rotated colour ones
  double offset_rms_mm = 0;    // and the offsets against the translated planes
  double normal_spread_deg = 0;  // in the direction the normals spread least (DepthColourOptions::min_normal_spread_deg)
  // 1 sigma per axis, from the residuals through the views' geometry (twice the residual RMS, at least 0.02 deg
  // and 0.1 mm: the figure does not see a bias both cameras share, such as a depth scale error).
  geometry::CalibrationSigma predicted;
};

// The depth frames of each still view (device time within the view's frames) and the board seen in them; `guess`:
// the published cam_from_cam_rgb, used only to find the board's face in the depth image. Throws InvalidInput with
// the reason: too few views with the board's face in depth, a face that is not flat, normals too alike.
DepthColourResult calibrateDepthToColour(const std::vector<HandEyeView>& views, const std::vector<sensors::DepthFrame>& depth,
                                         const model::MarkerDefinition& board, const geometry::Rigid3& guess,
                                         const DepthColourOptions& options = {});

}  // namespace hipnav::navigation
