// The operator's region of interest: a sphere in the depth camera's frame (selected in the GUI or by the headset's
// `select_roi x y z r` command). Depth pixels outside it are not processed.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "sensors/frames.h"

namespace hipnav::registration {

struct RoiSphere {
  Eigen::Vector3d centre_mm = Eigen::Vector3d::Zero();  // camera frame
  double radius_mm = 0;
  void validate() const;  // throws InvalidInput: a finite centre in front of the camera, radius 10..500 mm
};

// The pixel rectangle (inclusive) that can hold the sphere's points: the projection of its bounding box, clipped
// to the image; empty (min > max) when the sphere is out of view.
struct PixelBox {
  int col_min = 0, col_max = -1, row_min = 0, row_max = -1;
  bool empty() const { return col_min > col_max || row_min > row_max; }
};
PixelBox projectSphere(const sensors::PinholeIntrinsics& k, const Eigen::Vector3d& centre_mm, double radius_mm);

// The frame's points inside the ROI (camera frame, mm), every `stride`-th pixel in both directions of the ROI's
// pixel box. Throws InvalidInput for a frame whose image and intrinsics disagree or a stride outside 1..16.
std::vector<Eigen::Vector3f> cropToRoi(const sensors::DepthFrame& frame, const RoiSphere& roi, int stride);

}  // namespace hipnav::registration
