#include "registration/roi.h"

#include <algorithm>
#include <cmath>

#include "base/error.h"

namespace hipnav::registration {

void RoiSphere::validate() const {
  if (!centre_mm.allFinite() || !std::isfinite(radius_mm)) throw InvalidInput("ROI: centre and radius must be finite");
  if (radius_mm < 10 || radius_mm > 500) throw InvalidInput("ROI: the radius must be 10..500 mm");
  if (centre_mm.z() <= 0) throw InvalidInput("ROI: the centre must be in front of the camera (z > 0)");
}

PixelBox projectSphere(const sensors::PinholeIntrinsics& k, const Eigen::Vector3d& c, double r) {
  PixelBox box;
  if (k.width <= 0 || k.height <= 0) return box;
  if (c.z() - r <= 1.0) {  // the camera is inside or beside the sphere: all of the image
    return {0, k.width - 1, 0, k.height - 1};
  }
  double u_min = INFINITY, u_max = -INFINITY, v_min = INFINITY, v_max = -INFINITY;
  for (double z : {c.z() - r, c.z() + r})
    for (double x : {c.x() - r, c.x() + r})
      for (double y : {c.y() - r, c.y() + r}) {
        const double u = k.cx + k.fx * x / z, v = k.cy + k.fy * y / z;
        u_min = std::min(u_min, u);
        u_max = std::max(u_max, u);
        v_min = std::min(v_min, v);
        v_max = std::max(v_max, v);
      }
  box.col_min = std::max(0, static_cast<int>(std::floor(u_min)));
  box.col_max = std::min(k.width - 1, static_cast<int>(std::ceil(u_max)));
  box.row_min = std::max(0, static_cast<int>(std::floor(v_min)));
  box.row_max = std::min(k.height - 1, static_cast<int>(std::ceil(v_max)));
  return box;
}

std::vector<Eigen::Vector3f> cropToRoi(const sensors::DepthFrame& frame, const RoiSphere& roi, int stride) {
  const sensors::PinholeIntrinsics& k = frame.intrinsics;
  const sensors::ImageU16& depth = frame.depth_mm;
  if (depth.width != k.width || depth.height != k.height || depth.pixelCount() == 0 || !(k.fx > 0) || !(k.fy > 0))
    throw InvalidInput("depth frame: the image (" + std::to_string(depth.width) + "x" + std::to_string(depth.height) +
                       ") and its intrinsics (" + std::to_string(k.width) + "x" + std::to_string(k.height) + ") disagree");
  if (stride < 1 || stride > 16) throw InvalidInput("ROI crop: the stride must be 1..16");
  const PixelBox box = projectSphere(k, roi.centre_mm, roi.radius_mm);
  std::vector<Eigen::Vector3f> points;
  if (box.empty()) return points;
  const Eigen::Vector3f c = roi.centre_mm.cast<float>();
  const auto r2 = static_cast<float>(roi.radius_mm * roi.radius_mm);
  const auto inv_fx = static_cast<float>(1.0 / k.fx), inv_fy = static_cast<float>(1.0 / k.fy);
  const auto cx = static_cast<float>(k.cx), cy = static_cast<float>(k.cy);
  points.reserve(static_cast<size_t>((box.col_max - box.col_min) / stride + 1) * ((box.row_max - box.row_min) / stride + 1) / 2);
  for (int row = box.row_min; row <= box.row_max; row += stride)
    for (int col = box.col_min; col <= box.col_max; col += stride) {
      const std::uint16_t d = depth.at(row, col);
      if (d == 0) continue;
      const auto z = static_cast<float>(d);
      const Eigen::Vector3f p((static_cast<float>(col) - cx) * z * inv_fx, (static_cast<float>(row) - cy) * z * inv_fy, z);
      if ((p - c).squaredNorm() <= r2) points.push_back(p);
    }
  return points;
}

}  // namespace hipnav::registration
