// Open3D's point-to-plane ICP as a baseline of our tracking step, behind a header without Open3D types so that only
// open3d_icp.cpp compiles Open3D's headers. Two set-ups: Open3D's one-call RegistrationICP with its own stopping rule
// (its k-d tree built inside every call, as the API does), and a loop made of Open3D's parts (its k-d tree built
// once, its point-to-plane estimation with the Huber kernel we use) stopped by our rule on the pose increment.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

namespace hipnav::bench {

struct BaselineIcpResult {
  Eigen::Matrix4d femur_from_cam = Eigen::Matrix4d::Identity();
  int iterations = 0;
};

struct BaselineStoppingRule {
  double max_correspondence_mm = 5.0;
  int max_iterations = 30;
  double converged_translation_mm = 1e-3;  // the increment's translation ...
  double converged_rotation_rad = 1e-5;    // ... and rotation angle, both below: converged
  double huber_mm = 1.0;                   // the robust kernel (Open3D's HuberLoss)
};

class Open3dIcp {
 public:
  // The model's surface points and outward normals (femur frame, mm): the target of every alignment.
  Open3dIcp(const std::vector<Eigen::Vector3f>& model_points, const std::vector<Eigen::Vector3f>& model_normals);
  ~Open3dIcp();
  Open3dIcp(const Open3dIcp&) = delete;
  Open3dIcp& operator=(const Open3dIcp&) = delete;

  // open3d::pipelines::registration::RegistrationICP, point-to-plane with the Huber kernel, stopped by Open3D's rule
  // (change of fitness and of inlier RMSE both below 1e-6) or the iteration limit.
  BaselineIcpResult alignOneCall(const std::vector<Eigen::Vector3f>& scene_cam, const Eigen::Matrix4d& femur_from_cam_guess,
                                 const BaselineStoppingRule& rule) const;
  // The same estimation on correspondences from the k-d tree built once in the constructor, stopped by the rule.
  BaselineIcpResult alignSameRule(const std::vector<Eigen::Vector3f>& scene_cam, const Eigen::Matrix4d& femur_from_cam_guess,
                                  const BaselineStoppingRule& rule) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Open3D parallelises its loops with OpenMP; the baselines run on one thread, as ours and PCL's do.
void useOneOpenMpThread();

}  // namespace hipnav::bench
