#include "tracking/ir/stereo_tracker.h"

#include <chrono>
#include <cmath>

#include "base/error.h"
#include "tracking/ir/sphere_visibility.h"
#include "tracking/ir/step_timer.h"
#include "tracking/ir/sphere_centres.h"

namespace hipnav::tracking::ir {

void StereoTrackerOptions::validate() const {
  if (threshold.low > threshold.high || threshold.high > 255) throw InvalidInput("stereo tracker: threshold must be within [0, 255], low <= high");
  if (!(min_distance_mm > 0) || !(max_distance_mm >= min_distance_mm))
    throw InvalidInput("stereo tracker: need 0 < min_distance_mm <= max_distance_mm");
  if (!(epipolar_tolerance_px > 0)) throw InvalidInput("stereo tracker: epipolar_tolerance_px must be positive");
  if (!(centre_noise.across_px >= 0 && centre_noise.across_px_per_sqrt_area >= 0 && centre_noise.across_px + centre_noise.across_px_per_sqrt_area > 0))
    throw InvalidInput("stereo tracker: the centre noise model's across terms must be >= 0, not both 0");
  fit.validate();
}

bool triangulateMidpoint(const Eigen::Vector3d& o1, const Eigen::Vector3d& d1, const Eigen::Vector3d& o2,
                         const Eigen::Vector3d& d2, Eigen::Vector3d& point, double* gap) {
  const Eigen::Vector3d w = o1 - o2;
  const double b = d1.dot(d2), d = d1.dot(w), e = d2.dot(w);
  const double denom = 1 - b * b;
  if (denom < 1e-12) return false;
  const double s = (b * e - d) / denom, t = (e - b * d) / denom;
  if (s <= 0 || t <= 0) return false;  // behind a camera
  const Eigen::Vector3d p1 = o1 + s * d1, p2 = o2 + t * d2;
  point = 0.5 * (p1 + p2);
  if (gap) *gap = (p1 - p2).norm();
  return true;
}

StereoTargetTracker::StereoTargetTracker(std::vector<model::IrTargetDefinition> targets, StereoTrackerOptions options)
    : targets_(std::move(targets)), options_(options) {
  options_.validate();
  validateTargets(targets_, "stereo tracker");
}

namespace {

Eigen::Vector3d pixelRay(const sensors::PinholeIntrinsics& k, const Eigen::Vector2d& p) {
  return Eigen::Vector3d((p.x() - k.cx) / k.fx, (p.y() - k.cy) / k.fy, 1.0).normalized();
}

bool imageMatches(const sensors::ImageU8& image, const sensors::PinholeIntrinsics& k) {
  return image.width == k.width && image.height == k.height && image.channels == 1 && image.width >= 2 &&
         image.height >= 2 && image.data.size() == image.pixelCount() && k.fx > 0 && k.fy > 0 && std::isfinite(k.fx) &&
         std::isfinite(k.fy) && std::isfinite(k.cx) && std::isfinite(k.cy);
}

}  // namespace

IrTrackingResult StereoTargetTracker::track(const sensors::StereoIrFrame& frame) {
  const auto start = Clock::now();
  IrTrackingResult result;
  auto lostAll = [&](const std::string& reason) { result.targets = allLost(targets_, reason); };
  if (!imageMatches(frame.left, frame.left_intrinsics) || !imageMatches(frame.right, frame.right_intrinsics)) {
    lostAll("the stereo images do not match their intrinsics (size, one channel, focal length)");
    return result;
  }
  if (!frame.right_from_left.matrix().allFinite() || frame.right_from_left.translation().norm() < 1.0) {
    lostAll("the stereo pair's right_from_left is not a usable baseline");
    return result;
  }
  struct Seen {
    std::vector<Blob> blobs;
    std::vector<Eigen::Vector2d> centres;
  } seen[2];
  const sensors::ImageU8* images[2] = {&frame.left, &frame.right};
  const sensors::PinholeIntrinsics* intrinsics[2] = {&frame.left_intrinsics, &frame.right_intrinsics};
  double binarize_ms = 0, blobs_ms = 0;
  for (int i = 0; i < 2; ++i) {
    const ValidRegion region = wholeImage(images[i]->width, images[i]->height);
    auto t = Clock::now();
    binarize(*images[i], options_.threshold, region, runs_);
    binarize_ms += msSince(t);
    t = Clock::now();
    findBlobs(runs_, region, blobs_);
    result.blobs_found += static_cast<int>(blobs_.size());
    BlobFilter filter = sphereBlobFilter(targets_.front().sphere_diameter_mm, intrinsics[i]->fx, options_.min_distance_mm,
                                         options_.max_distance_mm);
    filter.min_roundness = options_.min_roundness;
    seen[i].blobs = filterBlobs(blobs_, filter);
    for (const Blob& b : seen[i].blobs)
      seen[i].centres.push_back(options_.method == IrMethod::rigid ? weightedCentre(*images[i], b) : Eigen::Vector2d(b.col, b.row));
    result.blobs_kept += static_cast<int>(seen[i].blobs.size());
    blobs_ms += msSince(t);
    if (static_cast<int>(seen[i].blobs.size()) > options_.fit.max_points) {
      result.times.binarize_ms = binarize_ms;
      result.times.blobs_ms = blobs_ms;
      lostAll(std::to_string(seen[i].blobs.size()) + " sphere-like blobs in one image, more than " +
              std::to_string(options_.fit.max_points) + ": a frame full of reflections");
      return result;
    }
  }
  result.times.binarize_ms = binarize_ms;
  result.times.blobs_ms = blobs_ms;

  // Epipolar matching and triangulation, in the left camera's frame: the right camera sits at left_from_right.
  auto t = Clock::now();
  const geometry::Rigid3 left_from_right = frame.right_from_left.inverse();
  const Eigen::Vector3d right_origin = left_from_right.translation();
  const Eigen::Matrix3d r_lr = left_from_right.rotation().toRotationMatrix();
  const auto& kr = frame.right_intrinsics;
  for (size_t a = 0; a < seen[0].centres.size(); ++a) {
    const Eigen::Vector3d left_ray = pixelRay(frame.left_intrinsics, seen[0].centres[a]);
    // The epipolar line in the right image: the projections of two points along the left ray.
    const Eigen::Vector3d p_near = frame.right_from_left * (options_.min_distance_mm * left_ray);
    const Eigen::Vector3d p_far = frame.right_from_left * (options_.max_distance_mm * left_ray);
    const Eigen::Vector2d e0(kr.cx + kr.fx * p_near.x() / p_near.z(), kr.cy + kr.fy * p_near.y() / p_near.z());
    const Eigen::Vector2d e1(kr.cx + kr.fx * p_far.x() / p_far.z(), kr.cy + kr.fy * p_far.y() / p_far.z());
    const Eigen::Vector2d dir = (e1 - e0).normalized();
    for (size_t b = 0; b < seen[1].centres.size(); ++b) {
      const Eigen::Vector2d q = seen[1].centres[b] - e0;
      const double along = q.dot(dir);
      // Written as "not within" so that a NaN never passes.
      if (!(along >= -options_.epipolar_tolerance_px && along <= (e1 - e0).norm() + options_.epipolar_tolerance_px)) continue;
      if (!(std::abs(q.x() * dir.y() - q.y() * dir.x()) <= options_.epipolar_tolerance_px)) continue;
      Eigen::Vector3d point;
      if (triangulateMidpoint(Eigen::Vector3d::Zero(), left_ray, right_origin, r_lr * pixelRay(kr, seen[1].centres[b]), point)) {
        result.points_mm.push_back(point);
        // Across the ray: the centre's pixel error at this range; along it: the disparity's, range^2 / (f b).
        auto sigma_px = [&](const Blob& blob) {
          return options_.centre_noise.across_px + options_.centre_noise.across_px_per_sqrt_area / std::sqrt(std::max(1, blob.area));
        };
        const double px = std::hypot(sigma_px(seen[0].blobs[a]), sigma_px(seen[1].blobs[b])) / std::sqrt(2.0);
        const double range = point.norm(), f = frame.left_intrinsics.fx, baseline = right_origin.norm();
        const double along = std::sqrt(2.0) * px * range * range / (f * baseline), across = px * range / f;
        result.point_covariances.push_back(geometry::rayCovariance(point, std::hypot(along, options_.centre_noise.along_floor_mm),
                                                         across + options_.centre_noise.across_floor_mm));
      }
    }
    if (static_cast<int>(result.points_mm.size()) > options_.fit.max_points) break;  // lost anyway: stop early
  }
  result.times.unproject_ms = msSince(t);

  t = Clock::now();
  if (result.points_mm.empty()) {
    const bool left_empty = seen[0].blobs.empty(), right_empty = seen[1].blobs.empty();
    lostAll(left_empty || right_empty ? std::string("no sphere-like blobs in the ") +
                                            (left_empty && right_empty ? "images" : left_empty ? "left image" : "right image")
                                      : "no blob pair agrees with the epipolar geometry");
  } else {
    const StereoSphereVisibility visibility(frame, options_.threshold);
    const SpherePoints measured{result.points_mm, options_.method == IrMethod::rigid ? result.point_covariances : std::vector<Eigen::Matrix3d>{},
                                &visibility};
    result.targets = reconstructTargets(measured, targets_, options_.fit, options_.method);
  }
  result.times.reconstruct_ms = msSince(t);
  result.times.total_ms = msSince(start);
  return result;
}

}  // namespace hipnav::tracking::ir
