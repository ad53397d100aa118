// Open3D 0.16 (Debian libopen3d-dev) as the baseline of our tracking step; see open3d_icp.h.
#include "open3d_icp.h"

#include <omp.h>

#include <Eigen/Geometry>
#include <atomic>
#include <open3d/geometry/KDTreeFlann.h>
#include <open3d/geometry/PointCloud.h>
#include <open3d/pipelines/registration/Registration.h>
#include <open3d/pipelines/registration/RobustKernel.h>
#include <open3d/pipelines/registration/TransformationEstimation.h>
#include <open3d/utility/Logging.h>
#include <string>

namespace hipnav::bench {

namespace o3r = open3d::pipelines::registration;

namespace {

open3d::geometry::PointCloud cloudOf(const std::vector<Eigen::Vector3f>& points) {
  open3d::geometry::PointCloud cloud;
  cloud.points_.reserve(points.size());
  for (const Eigen::Vector3f& p : points) cloud.points_.push_back(p.cast<double>());
  return cloud;
}

// RegistrationICP reports no iteration count in 0.16; it logs one debug line per iteration, which we count.
std::atomic<int> logged_iterations{0};

void countIterationsFromTheLog() {
  open3d::utility::Logger::GetInstance().SetPrintFunction([](const std::string& line) {
    if (line.find("ICP Iteration #") != std::string::npos) ++logged_iterations;
  });
  open3d::utility::SetVerbosityLevel(open3d::utility::VerbosityLevel::Debug);
}

}  // namespace

struct Open3dIcp::Impl {
  open3d::geometry::PointCloud target;
  open3d::geometry::KDTreeFlann tree;
};

Open3dIcp::Open3dIcp(const std::vector<Eigen::Vector3f>& model_points, const std::vector<Eigen::Vector3f>& model_normals)
    : impl_(std::make_unique<Impl>()) {
  impl_->target = cloudOf(model_points);
  impl_->target.normals_.reserve(model_normals.size());
  for (const Eigen::Vector3f& n : model_normals) impl_->target.normals_.push_back(n.cast<double>());
  impl_->tree.SetGeometry(impl_->target);
  countIterationsFromTheLog();
}

Open3dIcp::~Open3dIcp() = default;

BaselineIcpResult Open3dIcp::alignOneCall(const std::vector<Eigen::Vector3f>& scene_cam, const Eigen::Matrix4d& guess,
                                          const BaselineStoppingRule& rule) const {
  const o3r::TransformationEstimationPointToPlane estimation(std::make_shared<o3r::HuberLoss>(rule.huber_mm));
  logged_iterations = 0;
  const o3r::RegistrationResult r = o3r::RegistrationICP(cloudOf(scene_cam), impl_->target, rule.max_correspondence_mm,
                                                         guess, estimation,
                                                         o3r::ICPConvergenceCriteria(1e-6, 1e-6, rule.max_iterations));
  return {r.transformation_, logged_iterations.load()};
}

BaselineIcpResult Open3dIcp::alignSameRule(const std::vector<Eigen::Vector3f>& scene_cam, const Eigen::Matrix4d& guess,
                                           const BaselineStoppingRule& rule) const {
  const o3r::TransformationEstimationPointToPlane estimation(std::make_shared<o3r::HuberLoss>(rule.huber_mm));
  open3d::geometry::PointCloud moved = cloudOf(scene_cam);
  moved.Transform(guess);
  BaselineIcpResult result;
  result.femur_from_cam = guess;
  std::vector<int> index(1);
  std::vector<double> distance2(1);
  o3r::CorrespondenceSet correspondences;
  for (int iteration = 1; iteration <= rule.max_iterations; ++iteration) {
    result.iterations = iteration;
    // Each moved scene point with its nearest model point within the correspondence distance, as Open3D pairs them.
    correspondences.clear();
    for (int i = 0; i < int(moved.points_.size()); ++i)
      if (impl_->tree.SearchHybrid(moved.points_[size_t(i)], rule.max_correspondence_mm, 1, index, distance2) > 0)
        correspondences.emplace_back(i, index[0]);
    if (correspondences.size() < 6) break;
    const Eigen::Matrix4d update = estimation.ComputeTransformation(moved, impl_->target, correspondences);
    result.femur_from_cam = update * result.femur_from_cam;
    moved.Transform(update);
    const double angle = Eigen::AngleAxisd(Eigen::Matrix3d(update.topLeftCorner<3, 3>())).angle();
    if (angle < rule.converged_rotation_rad && update.topRightCorner<3, 1>().norm() < rule.converged_translation_mm) break;
  }
  return result;
}

void useOneOpenMpThread() { omp_set_num_threads(1); }

}  // namespace hipnav::bench
