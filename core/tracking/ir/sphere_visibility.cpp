// Hidden-sphere checks: project the sphere the fit left out and look at its disc in the images.
#include "tracking/ir/sphere_visibility.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "tracking/ir/sphere_centres.h"

namespace hipnav::tracking::ir {
namespace {

// Bilinear (u, v) of the map at a sub-pixel position (clamped inside), through the trackers' own unprojection.
Eigen::Vector2d mapAt(const sensors::UnprojectionMap& map, double col, double row) {
  const Eigen::Vector3d ray = unprojectRay(map, {col, row});
  return ray.head<2>() / ray.z();
}

std::string pixelText(const Eigen::Vector2d& p) {
  char text[48];
  std::snprintf(text, sizeof text, "(%.1f, %.1f)", p.x(), p.y());
  return text;
}

// Pixels of a disc, visited while `visit` returns true.
template <typename Visit>
void forDisc(int width, int height, const Eigen::Vector2d& centre, double radius_px, Visit visit) {
  const int r0 = std::max(0, static_cast<int>(std::floor(centre.y() - radius_px))),
            r1 = std::min(height - 1, static_cast<int>(std::ceil(centre.y() + radius_px)));
  const int c0 = std::max(0, static_cast<int>(std::floor(centre.x() - radius_px))),
            c1 = std::min(width - 1, static_cast<int>(std::ceil(centre.x() + radius_px)));
  for (int r = r0; r <= r1; ++r)
    for (int c = c0; c <= c1; ++c)
      if (std::hypot(c - centre.x(), r - centre.y()) <= radius_px) visit(r, c);
}

bool brightIn(const sensors::ImageU8& image, const Eigen::Vector2d& centre, double radius_px, ThresholdRange bright) {
  bool found = false;
  forDisc(image.width, image.height, centre, radius_px, [&](int r, int c) { found |= image.at(r, c) >= bright.low; });
  return found;
}

}  // namespace

std::optional<Eigen::Vector2d> projectThroughMap(const sensors::UnprojectionMap& map, const Eigen::Vector3d& point_mm) {
  if (!(point_mm.z() > 1e-6) || !point_mm.allFinite() || map.u.width < 2 || map.u.height < 2) return std::nullopt;
  const Eigen::Vector2d wanted(point_mm.x() / point_mm.z(), point_mm.y() / point_mm.z());
  const int cc = std::clamp(static_cast<int>(map.valid_centre_col), 0, map.u.width - 2);
  const int cr = std::clamp(static_cast<int>(map.valid_centre_row), 0, map.u.height - 2);
  const double fu = map.u.at(cr, cc + 1) - map.u.at(cr, cc), fv = map.v.at(cr + 1, cc) - map.v.at(cr, cc);
  if (!(std::abs(fu) > 1e-9 && std::abs(fv) > 1e-9)) return std::nullopt;
  Eigen::Vector2d p(cc + (wanted.x() - map.u.at(cr, cc)) / fu, cr + (wanted.y() - map.v.at(cr, cc)) / fv);
  for (int iteration = 0; iteration < 8; ++iteration) {
    if (!(p.x() >= 0 && p.x() <= map.u.width - 1 && p.y() >= 0 && p.y() <= map.u.height - 1)) return std::nullopt;
    const Eigen::Vector2d at = mapAt(map, p.x(), p.y());
    Eigen::Matrix2d jacobian;
    jacobian.col(0) = mapAt(map, p.x() + 0.5, p.y()) - mapAt(map, p.x() - 0.5, p.y());
    jacobian.col(1) = mapAt(map, p.x(), p.y() + 0.5) - mapAt(map, p.x(), p.y() - 0.5);
    if (!(std::abs(jacobian.determinant()) > 1e-18)) return std::nullopt;
    const Eigen::Vector2d step = jacobian.inverse() * (wanted - at);
    p += step;
    if (step.norm() < 1e-3) break;
  }
  if (!(p.x() >= 0 && p.x() <= map.u.width - 1 && p.y() >= 0 && p.y() <= map.u.height - 1)) return std::nullopt;
  return p;
}

HiddenSphereVerdict TofSphereVisibility::explainMissing(const Eigen::Vector3d& centre_mm, double radius_mm) const {
  if (centre_mm.z() <= radius_mm) return {true, "behind the sensor"};
  const sensors::UnprojectionMap& map = *frame_.unprojection;
  const auto pixel = projectThroughMap(map, centre_mm);
  if (!pixel) return {true, "outside the view"};
  // The sphere's radius in pixels from the map's local pixel size.
  const Eigen::Vector2d step = mapAt(map, pixel->x() + 0.5, pixel->y()) - mapAt(map, pixel->x() - 0.5, pixel->y());
  const double pixel_rad = step.norm() / (1 + mapAt(map, pixel->x(), pixel->y()).squaredNorm());
  const double radius_px = std::max(1.5, radius_mm / (centre_mm.norm() * std::max(pixel_rad, 1e-9)) + 1.0);
  const double from_centre = std::hypot(pixel->x() - map.valid_centre_col, pixel->y() - map.valid_centre_row);
  if (from_centre > map.valid_radius_px - radius_px) return {true, "outside the valid circle at " + pixelText(*pixel)};
  int disc = 0, bright = 0, nearer = 0;
  double nearest_gap = 0;
  // Clearly nearer: beyond the depth noise there (1 % of the range, at least 10 mm) in front of the sphere.
  const double front_z = centre_mm.z() - radius_mm, margin = std::max(10.0, 0.01 * centre_mm.z());
  forDisc(map.u.width, map.u.height, *pixel, radius_px, [&](int r, int c) {
    if (!map.isValidPixel(r, c)) return;
    ++disc;
    if (frame_.reflectivity.at(r, c) >= bright_.low) ++bright;
    const double z = map.axialDepth(r, c, frame_.depth_mm.at(r, c));
    if (z > 0 && z < front_z - margin) {
      ++nearer;
      nearest_gap = std::max(nearest_gap, front_z - z);
    }
  });
  if (bright > 0) return {true, "in a bright region not kept as a sphere at " + pixelText(*pixel)};
  if (disc > 0 && 2 * nearer >= disc)
    return {true, "occluded at " + pixelText(*pixel) + " (something up to " + std::to_string(static_cast<int>(nearest_gap)) + " mm nearer)"};
  return {false, "should be visible at " + pixelText(*pixel) + ", but nothing bright or nearer is there"};
}

HiddenSphereVerdict StereoSphereVisibility::explainMissing(const Eigen::Vector3d& centre_mm, double radius_mm) const {
  const Eigen::Vector3d in_right = frame_.right_from_left * centre_mm;
  const Eigen::Vector3d in_camera[2] = {centre_mm, in_right};
  const sensors::PinholeIntrinsics* intrinsics[2] = {&frame_.left_intrinsics, &frame_.right_intrinsics};
  const sensors::ImageU8* images[2] = {&frame_.left, &frame_.right};
  Eigen::Vector2d pixels[2];
  double radii[2];
  for (int i = 0; i < 2; ++i) {
    const Eigen::Vector3d& p = in_camera[i];
    const sensors::PinholeIntrinsics& k = *intrinsics[i];
    if (p.z() <= radius_mm) return {true, "behind a camera"};
    pixels[i] = {k.cx + k.fx * p.x() / p.z(), k.cy + k.fy * p.y() / p.z()};
    radii[i] = std::max(1.5, k.fx * radius_mm / p.norm() + 1.0);
    if (pixels[i].x() < radii[i] || pixels[i].y() < radii[i] || pixels[i].x() > k.width - 1 - radii[i] || pixels[i].y() > k.height - 1 - radii[i])
      return {true, std::string("outside the ") + (i == 0 ? "left" : "right") + " image"};
  }
  for (int i = 0; i < 2; ++i)
    if (brightIn(*images[i], pixels[i], radii[i], bright_))
      return {true, std::string("in a bright region not kept as a sphere in the ") + (i == 0 ? "left" : "right") + " image"};
  return {false, "should be visible at " + pixelText(pixels[0]) + " left and " + pixelText(pixels[1]) + " right, but both are dark"};
}

}  // namespace hipnav::tracking::ir
