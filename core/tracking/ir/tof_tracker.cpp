#include "tracking/ir/tof_tracker.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "base/error.h"
#include "tracking/ir/sphere_visibility.h"
#include "tracking/ir/step_timer.h"

namespace hipnav::tracking::ir {

const char* irMethodName(IrMethod method) { return method == IrMethod::rigid ? "rigid" : "lines"; }

std::vector<TargetPose> reconstructTargets(const SpherePoints& measured, const std::vector<model::IrTargetDefinition>& targets,
                                           const TargetFitOptions& fit_options, IrMethod method) {
  TargetFitOptions fit = fit_options;
  if (method == IrMethod::lines) fit.max_rms_mm = fit.max_predicted_error_mm = fit.max_predicted_rotation_deg = 1e9;
  std::vector<TargetPose> poses = fitTargets(measured, targets, fit);
  if (method == IrMethod::lines)
    for (size_t i = 0; i < poses.size(); ++i)
      if (poses[i].status == TargetStatus::ok) poses[i] = linesPose(measured.points, targets[i], poses[i]);
  return poses;
}

std::vector<TargetPose> allLost(const std::vector<model::IrTargetDefinition>& targets, const std::string& reason) {
  std::vector<TargetPose> poses;
  for (const auto& t : targets) poses.push_back(lostPose(t, reason));
  return poses;
}

void validateTargets(const std::vector<model::IrTargetDefinition>& targets, const std::string& who) {
  if (targets.empty()) throw InvalidInput(who + ": no targets to track");
  for (const auto& t : targets) {
    if (!(t.sphere_diameter_mm > 0 && t.sphere_diameter_mm <= 50))
      throw InvalidInput(who + ": target '" + t.name + "' has a sphere diameter outside (0, 50] mm");
    if (t.spheres_mm.size() < 3) throw InvalidInput(who + ": target '" + t.name + "' has fewer than 3 spheres");
    for (const auto& p : t.spheres_mm)
      if (!p.allFinite()) throw InvalidInput(who + ": target '" + t.name + "' has a non-finite sphere position");
    if (t.sphere_diameter_mm != targets.front().sphere_diameter_mm)
      throw InvalidInput(who + ": targets '" + targets.front().name + "' and '" + t.name +
                         "' have different sphere sizes; track them with two trackers");
  }
}

void TofTrackerOptions::validate() const {
  if (!(min_distance_mm > 0) || !(max_distance_mm >= min_distance_mm))
    throw InvalidInput("ToF tracker: need 0 < min_distance_mm <= max_distance_mm");
  if (!(min_roundness >= 0 && min_roundness <= 1)) throw InvalidInput("ToF tracker: min_roundness must be in [0, 1]");
  if (centre_margin_px < 1 || centre_margin_px > 10) throw InvalidInput("ToF tracker: centre_margin_px must be in [1, 10]");
  if (custom_threshold && threshold.low > threshold.high) throw InvalidInput("ToF tracker: threshold low > high");
  centre_noise.validate();
  fit.validate();
}

TofTargetTracker::TofTargetTracker(std::vector<model::IrTargetDefinition> targets, TofTrackerOptions options)
    : targets_(std::move(targets)), options_(options) {
  options_.validate();
  validateTargets(targets_, "ToF tracker");
}

namespace {

std::string frameProblem(const sensors::TofFrame& frame) {
  if (!frame.unprojection) return "the frame has no unprojection map";
  const auto& map = *frame.unprojection;
  const int w = frame.reflectivity.width, h = frame.reflectivity.height;
  if (frame.sensor.reflectivity_bits != 8 && frame.sensor.reflectivity_bits != 16)
    return "reflectivity of " + std::to_string(frame.sensor.reflectivity_bits) + " bits (8 or 16 expected)";
  if (map.u.data.size() != map.u.pixelCount() || map.v.data.size() != map.v.pixelCount() || map.u.channels != 1 || map.v.channels != 1)
    return "the unprojection map's buffers do not match its size";
  if (!(map.valid_centre_col >= 0 && map.valid_centre_col < w && map.valid_centre_row >= 0 && map.valid_centre_row < h &&
        map.valid_radius_px > 0 && map.valid_radius_px < 4.0 * (w + h)))
    return "the unprojection map's valid circle is not inside the image";
  if (w < 2 || h < 2 || frame.reflectivity.channels != 1) return "the reflectivity image is empty or not one channel";
  if (frame.depth_mm.width != w || frame.depth_mm.height != h || frame.depth_mm.channels != 1)
    return "depth " + std::to_string(frame.depth_mm.width) + "x" + std::to_string(frame.depth_mm.height) +
           " does not match reflectivity " + std::to_string(w) + "x" + std::to_string(h);
  if (map.u.width != w || map.u.height != h || map.v.width != w || map.v.height != h)
    return "the unprojection map is " + std::to_string(map.u.width) + "x" + std::to_string(map.u.height) +
           ", the frame " + std::to_string(w) + "x" + std::to_string(h);
  if (frame.reflectivity.data.size() != frame.reflectivity.pixelCount() || frame.depth_mm.data.size() != frame.depth_mm.pixelCount())
    return "the image buffers do not match their sizes";
  return "";
}

}  // namespace

IrTrackingResult TofTargetTracker::track(const sensors::TofFrame& frame) {
  const auto start = Clock::now();
  IrTrackingResult result;
  auto lostAll = [&](const std::string& reason) { result.targets = allLost(targets_, reason); };
  if (const std::string problem = frameProblem(frame); !problem.empty()) {
    lostAll(problem);
    return result;
  }
  if (frame.sensor.depth_step_mm > options_.max_depth_step_mm) {
    lostAll("depth coded in " + std::to_string(frame.sensor.depth_step_mm) + " mm steps (a video-coded stream): too coarse to "
            "trust the spheres' centres; stream the depth raw");
    return result;
  }
  const auto& map = *frame.unprojection;
  if (map_ != &map || map_owner_ != frame.unprojection) {
    map_owner_ = frame.unprojection;
    map_ = &map;
    region_ = validRegion(map);
    // The focal length at the centre, from the map's step per pixel (clamped to what a ToF sensor can have).
    const int cc = std::min(static_cast<int>(map.valid_centre_col), map.u.width - 2), cr = static_cast<int>(map.valid_centre_row);
    const double du = std::abs(map.u.at(cr, cc + 1) - map.u.at(cr, cc));
    const double focal = std::isfinite(du) && du > 0 ? std::clamp(1.0 / du, 20.0, 5000.0) : 200.0;
    filter_ = sphereBlobFilter(targets_.front().sphere_diameter_mm, focal, options_.min_distance_mm, options_.max_distance_mm);
    filter_.min_roundness = options_.min_roundness;
  }

  auto t = Clock::now();
  const ThresholdRange range = options_.custom_threshold ? options_.threshold : defaultThreshold(frame.sensor.reflectivity_bits);
  binarize(frame.reflectivity, range, region_, runs_);
  result.times.binarize_ms = msSince(t);

  t = Clock::now();
  findBlobs(runs_, region_, blobs_);
  const std::vector<Blob> kept = filterBlobs(blobs_, filter_);
  result.blobs_found = static_cast<int>(blobs_.size());
  result.blobs_kept = static_cast<int>(kept.size());
  result.times.blobs_ms = msSince(t);

  t = Clock::now();
  const double radius = targets_.front().sphere_diameter_mm / 2;
  for (const Blob& blob : kept) {
    const SphereCentre c = options_.method == IrMethod::rigid
                               ? sphereCentreFromDepth(frame, blob, weightedCentre(frame.reflectivity, blob, options_.centre_margin_px), radius,
                                                      range.low, options_.centre_noise)
                               : seedSphereCentre(frame, blob);
    if (c.ok) {
      result.points_mm.push_back(c.centre_mm);
      result.point_covariances.push_back(c.covariance);
    }
    if (static_cast<int>(result.points_mm.size()) > options_.fit.max_points) break;  // lost anyway: stop early
  }
  result.times.unproject_ms = msSince(t);

  t = Clock::now();
  if (kept.empty()) {
    lostAll(blobs_.empty() ? "no bright blobs" : std::to_string(blobs_.size()) + " bright blobs, none sphere-like");
  } else {
    const TofSphereVisibility visibility(frame, range);
    const SpherePoints measured{result.points_mm, options_.method == IrMethod::rigid ? result.point_covariances : std::vector<Eigen::Matrix3d>{},
                                &visibility};
    result.targets = reconstructTargets(measured, targets_, options_.fit, options_.method);
  }
  result.times.reconstruct_ms = msSince(t);
  result.times.total_ms = msSince(start);
  return result;
}

}  // namespace hipnav::tracking::ir
