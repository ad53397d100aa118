#include "registration/femur_tracker.h"

#include <cmath>
#include <optional>
#include <sstream>

#include "base/error.h"

namespace hipnav::registration {

const char* trackingStateName(TrackingState s) {
  switch (s) {
    case TrackingState::reinitialising: return "reinitialising";
    case TrackingState::tracking: return "tracking";
    case TrackingState::lost: return "lost";
  }
  return "unknown";
}

void TrackerOptions::validate() const {
  if (stride < 1 || stride > 16 || !(min_fitness > 0 && min_fitness <= 1) || !(max_rmse_mm > 0) || !(max_jump_mm > 0) ||
      !(max_jump_deg > 0) || min_points < 10)
    throw InvalidInput("femur tracker: bad options");
  global.validate();
}

FemurTracker::FemurTracker(std::shared_ptr<const FemurModel> model, const RoiSphere& roi, const TrackerOptions& options)
    : model_(std::move(model)), roi_(roi), options_(options) {
  if (!model_) throw InvalidInput("femur tracker: no model");
  roi_.validate();
  options_.validate();
}

void FemurTracker::setRoi(const RoiSphere& roi) {
  roi.validate();
  roi_ = roi;
  state_ = TrackingState::reinitialising;
  last_.reset();
  last_known_.reset();
  table_.reset();
}

void FemurTracker::cameraMoved(const geometry::Rigid3& cam_now_from_cam_before) {
  roi_.centre_mm = cam_now_from_cam_before * roi_.centre_mm;  // the region is about the femur, not the camera
  if (last_) last_ = cam_now_from_cam_before * *last_;
  if (last_known_) last_known_ = cam_now_from_cam_before * *last_known_;
  if (table_) {
    // n . p = d before; p_now = R p + t: n_now = R n, d_now = d + n_now . t.
    const Eigen::Vector3f normal = (cam_now_from_cam_before.rotationMatrix() * table_->normal.cast<double>()).cast<float>();
    table_->d += normal.dot(cam_now_from_cam_before.translation().cast<float>());
    table_->normal = normal;
  }
}

TrackingResult FemurTracker::update(const sensors::DepthFrame& frame) {
  TrackingResult r;
  std::vector<Eigen::Vector3f> points;
  try {
    points = cropToRoi(frame, roi_, options_.stride);
  } catch (const InvalidInput& e) {
    r.state = state_ = last_ ? TrackingState::lost : TrackingState::reinitialising;
    r.reason = std::string("bad frame: ") + e.what();
    last_.reset();
    return r;
  }
  r.roi_points = static_cast<int>(points.size());

  if (state_ == TrackingState::tracking && last_) {
    if (table_) points = withoutPlane(points, *table_, options_.global.plane_distance_mm);
    const IcpResult icp = alignSurface(points, model_->surface(), *last_, options_.icp);
    r.fitness = icp.fitness;
    r.rmse_mm = icp.rmse_mm;
    r.iterations = icp.iterations;
    r.termination = terminationName(icp.termination);
    const geometry::Rigid3 step = last_->inverse() * icp.cam_from_femur;
    const double jump_mm = (icp.cam_from_femur.translation() - last_->translation()).norm();
    const double jump_deg = step.rotationAngle() * 180.0 / 3.14159265358979323846;
    std::ostringstream why;
    if (static_cast<int>(points.size()) < options_.min_points)
      why << points.size() << " points in the region of interest";
    else if (icp.termination == IcpTermination::too_few_correspondences || icp.termination == IcpTermination::degenerate)
      why << "ICP: " << terminationName(icp.termination);
    else if (icp.fitness < options_.min_fitness)
      why << "fitness " << icp.fitness << " below " << options_.min_fitness;
    else if (icp.rmse_mm > options_.max_rmse_mm)
      why << "RMS " << icp.rmse_mm << " mm above " << options_.max_rmse_mm << " mm";
    else if (icp.constraint < options_.global.min_constraint)
      why << "an ambiguous view (constraint " << icp.constraint << "): too little besides the head";
    else if (jump_mm > options_.max_jump_mm || jump_deg > options_.max_jump_deg)
      why << "the pose jumped " << jump_mm << " mm, " << jump_deg << " deg in one frame";
    if (why.str().empty()) {
      r.state = state_ = TrackingState::tracking;
      r.pose_valid = true;
      r.cam_from_femur = icp.cam_from_femur;
      r.covariance = icp.covariance;
      last_ = icp.cam_from_femur;
    } else {
      r.state = state_ = TrackingState::lost;
      r.reason = why.str();
      last_.reset();
    }
  } else {
    // Lost on the frame before, or never found: search without a guess (on all the ROI: it finds the table again).
    r.global_run = true;
    const GlobalResult g = registerGlobally(points, *model_, options_.global);
    r.fitness = g.refined.fitness;
    r.rmse_mm = g.refined.rmse_mm;
    r.iterations = g.refined.iterations;
    r.termination = terminationName(g.refined.termination);
    // A view mostly hidden by a hand can be matched wrongly by the little that shows: (re)initialise only on a
    // clear view, as the seed's robot first moves the camera to one.
    std::optional<ObstacleReport> view;
    if (g.success) view = findObstacles(frame, *model_, g.cam_from_femur, options_.obstacles);
    if (g.success && !view->blocked() && view->occluded_fraction <= options_.max_occluded_to_initialise) {
      r.state = state_ = TrackingState::tracking;
      r.pose_valid = true;
      r.cam_from_femur = g.cam_from_femur;
      r.covariance = g.refined.covariance;
      last_ = g.cam_from_femur;
      if (g.table) table_ = g.table;
      last_known_ = g.cam_from_femur;
      if (options_.detect_obstacles) r.obstacles = view;
      return r;
    } else if (g.success) {
      r.state = state_ = TrackingState::reinitialising;
      std::ostringstream why;
      why << "the view is blocked (" << view->obstacle_points << " obstacle points, " << std::lround(100 * view->occluded_fraction)
          << " % of the femur occluded): registration waits for a clear view";
      r.reason = why.str();
    } else {
      r.state = state_ = TrackingState::reinitialising;
      r.reason = "global registration: " + g.reason;
    }
  }
  if (r.pose_valid) last_known_ = r.cam_from_femur;
  // Obstacles also while lost, in the cone to where the femur was last seen: what the robot needs to clear the view.
  if (options_.detect_obstacles && !r.obstacles && last_known_)
    r.obstacles = findObstacles(frame, *model_, r.pose_valid ? r.cam_from_femur : *last_known_, options_.obstacles);
  return r;
}

}  // namespace hipnav::registration
