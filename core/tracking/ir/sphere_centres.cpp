#include "tracking/ir/sphere_centres.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "base/error.h"
#include "geometry/pose_covariance.h"

namespace hipnav::tracking::ir {

void CentreNoiseModel::validate() const {
  if (!(prior_range_sd_per_mm >= 0 && prior_pixels >= 0 && along_floor_mm >= 0 && across_floor_mm >= 0 && across_px >= 0 &&
        across_px_per_sqrt_area >= 0))
    throw InvalidInput("sphere centre noise model: every term must be >= 0");
  if (!(prior_pixels > 0 || along_floor_mm > 0)) throw InvalidInput("sphere centre noise model: a centre seen by one pixel needs a prior or a floor");
}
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

namespace {

// One depth pixel's estimate of the centre's range along the ray, and its variance.
struct RangeSample {
  double range;
  double variance;
};

double medianOf(std::vector<double> v) {
  const auto mid = v.begin() + static_cast<long>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  double m = *mid;
  if (v.size() % 2 == 0) m = 0.5 * (m + *std::max_element(v.begin(), mid));
  return m;
}

// Each valid depth pixel of the blob is a point of the sphere's near surface, which puts the centre at
// along + sqrt(R^2 - perp^2) on the ray. Near the silhouette that square root is steep, and a pixel's depth
// averages its whole footprint (half a pixel, `half_pixel_mm`, either way), so such pixels weigh less: their
// variance is the range noise plus the footprint times the slope.
// A pixel's depth (mm, 0 = none): a coarse coding's value is its step's low end, so the step's middle.
double depthAt(const sensors::TofFrame& frame, int r, int c) {
  const std::uint16_t d = frame.depth_mm.at(r, c);
  return d == 0 ? 0.0 : d + 0.5 * (frame.sensor.depth_step_mm - 1);
}

std::vector<RangeSample> rangeSamples(const sensors::TofFrame& frame, const Blob& blob, const Eigen::Vector3d& ray, double radius_mm,
                                      std::uint16_t bright, double pixel_sd_mm, double half_pixel_mm) {
  const auto& map = *frame.unprojection;
  std::vector<RangeSample> samples;
  // The blob's own (saturated) pixels see only the sphere; its neighbours mix sphere and background (flying
  // pixels), so they are used only when the blob has no valid depth at all.
  for (int pass = 0; pass < 2 && samples.empty(); ++pass) {
    const int grow = pass;
    const int r0 = std::max(0, blob.row_min - grow), r1 = std::min(frame.depth_mm.height - 1, blob.row_max + grow);
    const int c0 = std::max(0, blob.col_min - grow), c1 = std::min(frame.depth_mm.width - 1, blob.col_max + grow);
    for (int r = r0; r <= r1; ++r)
      for (int c = c0; c <= c1; ++c) {
        const double z = depthAt(frame, r, c);
        if (z <= 0 || !map.isValidPixel(r, c) || (pass == 0 && frame.reflectivity.at(r, c) < bright)) continue;
        const Eigen::Vector3d p = map.point(r, c, z);
        const double along = p.dot(ray);
        const double perp_sq = (p - along * ray).squaredNorm();
        if (!(perp_sq < radius_mm * radius_mm) || !p.allFinite()) continue;  // beside the silhouette (or NaN)
        const double depth = std::sqrt(radius_mm * radius_mm - perp_sq);
        const double slope_sq = perp_sq / std::max(depth * depth, 1e-6);
        samples.push_back({along + depth, pixel_sd_mm * pixel_sd_mm + slope_sq * half_pixel_mm * half_pixel_mm});
      }
  }
  return samples;
}

}  // namespace

SphereCentre sphereCentreFromDepth(const sensors::TofFrame& frame, const Blob& blob, const Eigen::Vector2d& centre_px,
                                   double radius_mm, std::uint16_t bright, const CentreNoiseModel& noise) {
  SphereCentre out;
  const auto& map = *frame.unprojection;
  const Eigen::Vector3d ray = unprojectRay(map, centre_px);
  // One pixel's width at the centre, from the map (not necessarily a pinhole), and the range there.
  const double pixel_rad = (unprojectRay(map, centre_px + Eigen::Vector2d(0.5, 0)) - unprojectRay(map, centre_px - Eigen::Vector2d(0.5, 0))).norm();
  const double rough_range = [&] {
    const int r = std::clamp(static_cast<int>(std::lround(centre_px.y())), 0, frame.depth_mm.height - 1);
    const int c = std::clamp(static_cast<int>(std::lround(centre_px.x())), 0, frame.depth_mm.width - 1);
    return frame.depth_mm.at(r, c) > 0 ? map.axialDepth(r, c, depthAt(frame, r, c)) / std::max(ray.z(), 1e-3) : 600.0;
  }();
  const double prior_sd = std::max(noise.prior_range_sd_per_mm * rough_range, 0.05);
  const std::vector<RangeSample> samples = rangeSamples(frame, blob, ray, radius_mm, bright, prior_sd, 0.5 * pixel_rad * rough_range);
  if (samples.empty()) {
    out.reason = "no valid depth on the sphere";
    return out;
  }
  // Robust: drop ranges more than 3 robust sigmas (at least 2 mm) from the median, then the inverse-variance mean.
  std::vector<double> ranges, deviations;
  for (const auto& sample : samples) ranges.push_back(sample.range);
  const double m = medianOf(ranges);
  for (double r : ranges) deviations.push_back(std::abs(r - m));
  const double limit = std::max(2.0, 3 * 1.4826 * medianOf(deviations));
  double weights = 0, weighted = 0, sum = 0, sum_sq = 0;
  int n = 0;
  for (const auto& sample : samples)
    if (std::abs(sample.range - m) <= limit) {
      weights += 1 / sample.variance;
      weighted += sample.range / sample.variance;
      sum += sample.range;
      sum_sq += sample.range * sample.range;
      ++n;
    }
  const double range = weighted / weights;
  double chi2 = 0;
  for (const auto& sample : samples)
    if (std::abs(sample.range - m) <= limit) chi2 += (sample.range - range) * (sample.range - range) / sample.variance;
  out.ok = true;
  out.depth_pixels = n;
  out.centre_mm = range * ray;
  const double mean = sum / n;
  out.range_sd_mm = n > 1 ? std::sqrt(std::max(0.0, (sum_sq - n * mean * mean) / (n - 1))) : 0;
  // The pixels' own spread against the model's, pooled with the model (worth prior_pixels): few pixels say little.
  const double scale_sq = (noise.prior_pixels + chi2) / std::max(1e-9, noise.prior_pixels + n - 1);
  // A coarse depth coding's error is shared by the sphere's pixels (their depths lie within a few mm): a floor, the
  // step's spread and, as the step comes from a lossy video codec, its loss, a quarter step (the AHAT's H.264 at the
  // client's default bitrate: 0.84 mm mean beyond the steps, tests/core/devices/hl2ss_live_test.cpp).
  const double step = frame.sensor.depth_step_mm;
  const double coding_sq = step > 1 ? (step * step - 1) / 12 + (step / 4) * (step / 4) : 0.0;
  const double along = std::sqrt(scale_sq / weights + noise.along_floor_mm * noise.along_floor_mm + coding_sq);
  const double across =
      noise.across_floor_mm + (noise.across_px + noise.across_px_per_sqrt_area / std::sqrt(std::max(1, blob.area))) * pixel_rad * range;
  out.covariance = geometry::rayCovariance(ray, along, across);
  return out;
}

SphereCentre seedSphereCentre(const sensors::TofFrame& frame, const Blob& blob) {
  SphereCentre out;
  const auto& map = *frame.unprojection;
  double sum = 0;
  int n = 0;
  for (int r = blob.row_min; r <= blob.row_max; ++r)
    for (int c = blob.col_min; c <= blob.col_max; ++c) {
      const double z = frame.depth_mm.at(r, c) > 0 ? map.axialDepth(r, c, depthAt(frame, r, c)) : 0.0;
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
