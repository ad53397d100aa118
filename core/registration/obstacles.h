// Obstacles between the depth camera and the femur: the cone from the camera centre to the femur's bounding
// sphere. A depth point inside the cone and in front of the sphere, or inside the sphere with no femur surface
// near it and nearer than the sphere's centre, is an obstacle. The occluded fraction is the share of the femur's
// camera-facing surface (its own occlusions taken out) where the camera measures something nearer than the femur.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "geometry/rigid3.h"
#include "registration/femur_model.h"
#include "sensors/frames.h"

namespace hipnav::registration {

struct ObstacleOptions {
  int stride = 2;                  // pixels
  double surface_margin_mm = 8.0;  // nearer than the femur by this much: occluding
  int min_obstacle_points = 20;    // fewer is noise, not an obstacle
};

struct ObstacleReport {
  int obstacle_points = 0;
  Eigen::Vector3d obstacle_centre_mm = Eigen::Vector3d::Zero();  // camera frame; valid with obstacle_points > 0
  std::vector<Eigen::Vector3f> points_mm;  // the obstacle points (camera frame), for display; empty below the minimum
  double occluded_fraction = 0;    // of the femur's visible surface samples with a depth measurement
  int femur_samples = 0;           // camera-facing, unoccluded-by-itself samples that had a measurement
  bool blocked() const { return obstacle_points > 0; }
};

ObstacleReport findObstacles(const sensors::DepthFrame& frame, const FemurModel& model, const geometry::Rigid3& cam_from_femur,
                             const ObstacleOptions& options = {});

}  // namespace hipnav::registration
