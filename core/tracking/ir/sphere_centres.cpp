#include "tracking/ir/sphere_centres.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace hipnav::tracking::ir {
namespace {

template <typename T>
Eigen::Vector2d centroid(const sensors::Image<T>& image, const Blob& blob, int margin) {
  const int r0 = std::max(0, blob.row_min - margin), r1 = std::min(image.height - 1, blob.row_max + margin);
  const int c0 = std::max(0, blob.col_min - margin), c1 = std::min(image.width - 1, blob.col_max + margin);
  // The background: the median of the box's outer ring.
  std::vector<double> ring;
  for (int r = r0; r <= r1; ++r)
    for (int c = c0; c <= c1; ++c)
      if (r == r0 || r == r1 || c == c0 || c == c1) ring.push_back(image.at(r, c));
  std::nth_element(ring.begin(), ring.begin() + static_cast<long>(ring.size() / 2), ring.end());
  const double background = ring.empty() ? 0 : ring[ring.size() / 2];
  double sum = 0, sum_c = 0, sum_r = 0;
  for (int r = r0 + 1; r < r1; ++r)
    for (int c = c0 + 1; c < c1; ++c) {
      const double w = image.at(r, c) - background;
      if (w <= 0) continue;
      sum += w;
      sum_c += w * c;
      sum_r += w * r;
    }
  if (!(sum > 0)) return {blob.col, blob.row};
  return {sum_c / sum, sum_r / sum};
}

}  // namespace

Eigen::Vector2d weightedCentre(const sensors::ImageU16& image, const Blob& blob, int margin) {
  return centroid(image, blob, margin);
}
Eigen::Vector2d weightedCentre(const sensors::ImageU8& image, const Blob& blob, int margin) {
  return centroid(image, blob, margin);
}

Eigen::Vector3d unprojectRay(const sensors::UnprojectionMap& map, const Eigen::Vector2d& p) {
  const double col = std::clamp(p.x(), 0.0, map.u.width - 1.0), row = std::clamp(p.y(), 0.0, map.u.height - 1.0);
  const int c0 = std::min(static_cast<int>(col), map.u.width - 2), r0 = std::min(static_cast<int>(row), map.u.height - 2);
  const double fc = col - c0, fr = row - r0;
  auto lerp = [&](const sensors::ImageF32& m) {
    const double top = (1 - fc) * m.at(r0, c0) + fc * m.at(r0, c0 + 1);
    const double bottom = (1 - fc) * m.at(r0 + 1, c0) + fc * m.at(r0 + 1, c0 + 1);
    return (1 - fr) * top + fr * bottom;
  };
  return Eigen::Vector3d(lerp(map.u), lerp(map.v), 1.0).normalized();
}

SphereCentre sphereCentreFromDepth(const sensors::TofFrame& frame, const Blob& blob, const Eigen::Vector2d& centre_px,
                                   double radius_mm, std::uint16_t bright) {
  SphereCentre out;
  const auto& map = *frame.unprojection;
  const Eigen::Vector3d ray = unprojectRay(map, centre_px);
  std::vector<double> ranges;
  // The blob's own (saturated) pixels see only the sphere; its neighbours mix sphere and background (flying
  // pixels), so they are used only when the blob has no valid depth at all.
  for (int pass = 0; pass < 2 && ranges.empty(); ++pass) {
    ranges.clear();
    const int grow = pass;
    const int r0 = std::max(0, blob.row_min - grow), r1 = std::min(frame.depth_mm.height - 1, blob.row_max + grow);
    const int c0 = std::max(0, blob.col_min - grow), c1 = std::min(frame.depth_mm.width - 1, blob.col_max + grow);
    for (int r = r0; r <= r1; ++r)
      for (int c = c0; c <= c1; ++c) {
        const double z = frame.depth_mm.at(r, c);
        if (z <= 0 || !map.isValidPixel(r, c) || (pass == 0 && frame.reflectivity.at(r, c) < bright)) continue;
        const Eigen::Vector3d p = z * Eigen::Vector3d(map.u.at(r, c), map.v.at(r, c), 1.0);
        // The centre C = s * ray with |p - C| = R, on the near side: s = along + sqrt(R^2 - perp^2).
        const double along = p.dot(ray);
        const double perp_sq = (p - along * ray).squaredNorm();
        if (!(perp_sq < radius_mm * radius_mm) || !p.allFinite()) continue;  // beside the silhouette (or NaN)
        ranges.push_back(along + std::sqrt(radius_mm * radius_mm - perp_sq));
      }
  }
  if (ranges.empty()) {
    out.reason = "no valid depth on the sphere";
    return out;
  }
  auto median = [](std::vector<double> v) {
    const auto mid = v.begin() + static_cast<long>(v.size() / 2);
    std::nth_element(v.begin(), mid, v.end());
    double m = *mid;
    if (v.size() % 2 == 0) m = 0.5 * (m + *std::max_element(v.begin(), mid));
    return m;
  };
  // Robust: drop ranges more than 3 robust sigmas (at least 2 mm) from the median, then average the rest.
  const double m = median(ranges);
  std::vector<double> deviations;
  for (double s : ranges) deviations.push_back(std::abs(s - m));
  const double limit = std::max(2.0, 3 * 1.4826 * median(deviations));
  double sum = 0;
  int n = 0;
  for (double s : ranges)
    if (std::abs(s - m) <= limit) {
      sum += s;
      ++n;
    }
  out.ok = true;
  out.depth_pixels = n;
  out.centre_mm = (sum / n) * ray;
  return out;
}

SphereCentre seedSphereCentre(const sensors::TofFrame& frame, const Blob& blob) {
  SphereCentre out;
  const auto& map = *frame.unprojection;
  double sum = 0;
  int n = 0;
  for (int r = blob.row_min; r <= blob.row_max; ++r)
    for (int c = blob.col_min; c <= blob.col_max; ++c) {
      const double z = frame.depth_mm.at(r, c);
      if (z > 0 && frame.reflectivity.at(r, c) >= defaultThreshold(frame.sensor.reflectivity_bits).low) {
        sum += z;
        ++n;
      }
    }
  if (n == 0) {
    out.reason = "no valid depth on the sphere";
    return out;
  }
  const int row = static_cast<int>(std::lround(blob.row)), col = static_cast<int>(std::lround(blob.col));
  out.ok = true;
  out.depth_pixels = n;
  out.centre_mm = (sum / n) * Eigen::Vector3d(map.u.at(row, col), map.v.at(row, col), 1.0);
  return out;
}

}  // namespace hipnav::tracking::ir
