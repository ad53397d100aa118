#include "registration/obstacles.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "registration/roi.h"

namespace hipnav::registration {

ObstacleReport findObstacles(const sensors::DepthFrame& frame, const FemurModel& model, const geometry::Rigid3& cam_from_femur,
                             const ObstacleOptions& o) {
  ObstacleReport report;
  const sensors::PinholeIntrinsics& k = frame.intrinsics;
  const sensors::ImageU16& depth = frame.depth_mm;
  if (depth.width != k.width || depth.height != k.height || depth.pixelCount() == 0) return report;
  const Eigen::Vector3d c = cam_from_femur * model.bounds().centre_mm;
  const double r = model.bounds().radius_mm, range = c.norm();
  if (!(range > r)) return report;  // the camera inside the sphere: no cone
  const double cos_half = std::sqrt(1.0 - (r / range) * (r / range));
  const Eigen::Vector3f axis = (c / range).cast<float>();
  const geometry::Rigid3 femur_from_cam = cam_from_femur.inverse();
  const Eigen::Matrix3f R = femur_from_cam.rotationMatrix().cast<float>();
  const Eigen::Vector3f t = femur_from_cam.translation().cast<float>();

  // Obstacle points: the cone's footprint in the image is the sphere's.
  const PixelBox box = projectSphere(k, c, r);
  const int stride = std::max(1, o.stride);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int count = 0;
  std::vector<Eigen::Vector3f> obstacle_points;
  for (int row = box.row_min; row <= box.row_max && !box.empty(); row += stride)
    for (int col = box.col_min; col <= box.col_max; col += stride) {
      const std::uint16_t d = depth.at(row, col);
      if (d == 0) continue;
      const auto z = static_cast<float>(d);
      const Eigen::Vector3f p((static_cast<float>(col) - float(k.cx)) * z / float(k.fx), (static_cast<float>(row) - float(k.cy)) * z / float(k.fy), z);
      const float dist = p.norm();
      if (p.dot(axis) < dist * cos_half) continue;  // outside the cone
      const bool before_sphere = dist < range - r;
      const bool inside_unexplained = dist < range && (p.cast<double>() - c).norm() < r && model.surface().grid.lookup(R * p + t) < 0;
      if (before_sphere || inside_unexplained) {
        sum += p.cast<double>();
        ++count;
        obstacle_points.push_back(p);
      }
    }
  if (count >= o.min_obstacle_points) {
    report.obstacle_points = count;
    report.obstacle_centre_mm = sum / count;
    report.points_mm = std::move(obstacle_points);
  }

  // Occlusion of the femur: its camera-facing samples, with a coarse z-buffer of the femur itself so the far side
  // of the neck behind the head is not counted as occluded by an obstacle.
  constexpr int kBlock = 4;
  const int bw = (k.width + kBlock - 1) / kBlock, bh = (k.height + kBlock - 1) / kBlock;
  std::vector<float> zbuffer(static_cast<size_t>(bw) * bh, std::numeric_limits<float>::infinity());
  struct Sample {
    int col, row;
    float z;
  };
  std::vector<Sample> samples;
  const Eigen::Matrix3f Rc = cam_from_femur.rotationMatrix().cast<float>();
  const Eigen::Vector3f tc = cam_from_femur.translation().cast<float>();
  const auto& points = model.surface().points;
  const auto& normals = model.surface().normals;
  const size_t step = std::max<size_t>(1, points.size() / 4000);
  for (size_t i = 0; i < points.size(); i += step) {
    const Eigen::Vector3f p = Rc * points[i] + tc;
    if (p.z() <= 1 || (Rc * normals[i]).dot(p) >= 0) continue;  // behind the camera or facing away
    const int col = static_cast<int>(std::lround(k.cx + k.fx * p.x() / p.z())), row = static_cast<int>(std::lround(k.cy + k.fy * p.y() / p.z()));
    if (col < 0 || row < 0 || col >= k.width || row >= k.height) continue;
    float& zb = zbuffer[static_cast<size_t>(row / kBlock) * bw + col / kBlock];
    zb = std::min(zb, p.z());
    samples.push_back({col, row, p.z()});
  }
  int occluded = 0, seen = 0;
  const auto margin = static_cast<float>(o.surface_margin_mm);
  for (const Sample& s : samples) {
    if (s.z > zbuffer[static_cast<size_t>(s.row / kBlock) * bw + s.col / kBlock] + 3 * margin) continue;  // behind the femur itself
    const std::uint16_t d = depth.at(s.row, s.col);
    if (d == 0) continue;
    const float measured = d;
    if (measured < s.z - margin) {
      ++occluded;
      ++seen;
    } else if (measured <= s.z + margin) {
      ++seen;
    }
  }
  report.femur_samples = seen;
  report.occluded_fraction = seen > 0 ? double(occluded) / seen : 0.0;
  return report;
}

}  // namespace hipnav::registration
