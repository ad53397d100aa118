#include "registration/surface_icp.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "base/error.h"

namespace hipnav::registration {

const char* terminationName(IcpTermination t) {
  switch (t) {
    case IcpTermination::converged: return "converged";
    case IcpTermination::max_iterations: return "max_iterations";
    case IcpTermination::too_few_correspondences: return "too_few_correspondences";
    case IcpTermination::degenerate: return "degenerate";
  }
  return "unknown";
}

namespace {

// The scene points that fit the camera-facing model surface within max_d at femur_from_cam (R, t): each in the model
// frame with its closest model point's normal and its point-to-plane residual.
struct Inlier {
  Eigen::Vector3d point, normal;
  double residual;
};
std::vector<Inlier> inliersAt(const std::vector<Eigen::Vector3f>& scene, const SurfaceModel& model, const Eigen::Matrix3f& R,
                              const Eigen::Vector3f& t, float max_d) {
  std::vector<Inlier> inliers;
  for (const Eigen::Vector3f& p : scene) {
    const Eigen::Vector3f q = R * p + t;
    const int i = model.grid.lookup(q);
    if (i < 0) continue;
    const Eigen::Vector3f& n = model.normals[static_cast<size_t>(i)];
    const Eigen::Vector3f& m = model.points[static_cast<size_t>(i)];
    const float r = n.dot(q - m);
    if (n.dot(t - m) <= 0 || std::abs(r) > max_d) continue;
    inliers.push_back({q.cast<double>(), n.cast<double>(), double(r)});
  }
  return inliers;
}

double constraintOf(const std::vector<Inlier>& inliers) {
  if (inliers.size() < 6) return 0;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const Inlier& in : inliers) c += in.point;
  c /= double(inliers.size());
  double r2 = 0;
  for (const Inlier& in : inliers) r2 += (in.point - c).squaredNorm();
  const double radius = std::sqrt(r2 / double(inliers.size()));
  if (!(radius > 0)) return 0;
  Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
  for (const Inlier& in : inliers) {
    Eigen::Matrix<double, 6, 1> J;
    J << ((in.point - c) / radius).cross(in.normal), in.normal;
    A += J * J.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(A);
  const auto& ev = eig.eigenvalues();
  return ev(5) > 0 ? std::max(0.0, ev(0)) / ev(5) : 0.0;
}

// The covariance of cam_from_femur at the final femur_from_cam (R, t): the unweighted normal matrix of the inliers,
// whose increments are q' = exp(w) q + v in the model frame, with their residual variance.
geometry::PoseCovariance icpCovariance(const std::vector<Inlier>& inliers, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                                       double independent_points) {
  const geometry::PoseCovariance unconstrained = geometry::PoseCovariance::Identity() * 1e6;
  const auto n = static_cast<int>(inliers.size());
  if (n < 6) return unconstrained;
  Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
  double sum_r2 = 0;
  for (const Inlier& in : inliers) {
    Eigen::Matrix<double, 6, 1> J;
    J << in.point.cross(in.normal), in.normal;
    A += J * J.transpose();
    sum_r2 += in.residual * in.residual;
  }
  const Eigen::LDLT<Eigen::Matrix<double, 6, 6>> solver(A);
  if (solver.info() != Eigen::Success) return unconstrained;
  const double variance = sum_r2 / std::max(1, n - 6);
  const double correlation = std::max(1.0, double(n) / independent_points);
  const Eigen::Matrix<double, 6, 6> increment = variance * correlation * solver.solve(Eigen::Matrix<double, 6, 6>::Identity());
  // (w, v) of femur_from_cam in the convention's (dw, dv): t' = exp(w) t + v, so dv = v - [t]x w.
  Eigen::Matrix<double, 6, 6> to_convention = Eigen::Matrix<double, 6, 6>::Identity();
  to_convention.bottomLeftCorner<3, 3>() << 0, t.z(), -t.y(), -t.z(), 0, t.x(), t.y(), -t.x(), 0;
  const geometry::PoseCovariance femur_from_cam = to_convention * increment * to_convention.transpose();
  const geometry::PoseCovariance out = geometry::inverseCovariance(geometry::Rigid3(R, t), femur_from_cam);
  return out.allFinite() ? out : unconstrained;
}

}  // namespace

IcpResult alignSurface(const std::vector<Eigen::Vector3f>& scene, const SurfaceModel& model, const geometry::Rigid3& guess,
                       const IcpOptions& o) {
  if (o.max_iterations < 1 || !(o.min_correspondence_mm > 0) || !(o.max_correspondence_mm >= o.min_correspondence_mm) ||
      !(o.huber_mm > 0) || o.min_correspondences < 6 || !(o.independent_points >= 6))
    throw InvalidInput("ICP: bad options");
  // Work in float on femur_from_cam (R, t): model-frame residuals need the scene points carried into the model.
  Eigen::Matrix3d R = guess.inverse().rotationMatrix();
  Eigen::Vector3d t = guess.inverse().translation();
  double max_distance = o.max_correspondence_mm;
  IcpResult result;
  result.termination = IcpTermination::max_iterations;
  // One pass over the scene at a pose: correspondences, and (with A, b) the normal equations of the step.
  struct Pass {
    int inliers = 0;
    double sum_r2 = 0;
  };
  auto pass = [&](float max_d, Eigen::Matrix<double, 6, 6>* A, Eigen::Matrix<double, 6, 1>* b) {
    const Eigen::Matrix3f Rf = R.cast<float>();
    const Eigen::Vector3f tf = t.cast<float>();
    // The camera's centre in the model frame: a model point faces the camera when its normal points towards it.
    const Eigen::Vector3f eye = tf;
    const auto huber = static_cast<float>(o.huber_mm);
    Pass out;
    for (const Eigen::Vector3f& p : scene) {
      const Eigen::Vector3f q = Rf * p + tf;
      const int i = model.grid.lookup(q);
      if (i < 0) continue;
      const Eigen::Vector3f& n = model.normals[static_cast<size_t>(i)];
      const Eigen::Vector3f& m = model.points[static_cast<size_t>(i)];
      if (n.dot(eye - m) <= 0) continue;  // the back of the bone cannot be seen
      const float r = n.dot(q - m);
      if (std::abs(r) > max_d || (q - m).squaredNorm() > max_d * max_d) continue;
      ++out.inliers;
      out.sum_r2 += double(r) * r;
      if (!A) continue;
      const float w = std::abs(r) <= huber ? 1.0f : huber / std::abs(r);
      Eigen::Matrix<float, 6, 1> J;
      J << q.cross(n), n;
      *A += (w * J * J.transpose()).cast<double>();
      *b += (w * r * J).cast<double>();
    }
    return out;
  };
  for (int iteration = 1; iteration <= o.max_iterations; ++iteration) {
    result.iterations = iteration;
    Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Zero();
    const Pass step = pass(static_cast<float>(max_distance), &A, &b);
    const int inliers = step.inliers;
    const double sum_r2 = step.sum_r2;
    result.correspondences = inliers;
    if (inliers < o.min_correspondences) {
      result.termination = IcpTermination::too_few_correspondences;
      break;
    }
    const Eigen::LDLT<Eigen::Matrix<double, 6, 6>> solver(A);
    if (solver.info() != Eigen::Success || !(solver.rcond() > 1e-12)) {
      result.termination = IcpTermination::degenerate;
      break;
    }
    const Eigen::Matrix<double, 6, 1> x = solver.solve(-b);
    // Left-multiplied increment: q' = exp(w) q + v.
    const Eigen::Vector3d w = x.head<3>(), v = x.tail<3>();
    const double angle = w.norm();
    const Eigen::Matrix3d dR = angle > 0 ? Eigen::AngleAxisd(angle, w / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
    R = dR * R;
    t = dR * t + v;
    const double rms = std::sqrt(sum_r2 / inliers);
    max_distance = std::clamp(3.0 * rms, o.min_correspondence_mm, max_distance);
    if (angle < o.converged_rotation_rad && v.norm() < o.converged_translation_mm) {
      result.termination = IcpTermination::converged;
      break;
    }
  }
  // Keep the rotation orthonormal after many small updates.
  const Eigen::Quaterniond q(R);
  const geometry::Rigid3 femur_from_cam(q.normalized(), t);
  result.cam_from_femur = femur_from_cam.inverse();
  R = femur_from_cam.rotationMatrix();
  const Pass final_pass = pass(static_cast<float>(o.fitness_distance_mm), nullptr, nullptr);
  const std::vector<Inlier> inliers = inliersAt(scene, model, R.cast<float>(), t.cast<float>(), static_cast<float>(o.fitness_distance_mm));
  result.constraint = constraintOf(inliers);
  result.covariance = icpCovariance(inliers, R, t, o.independent_points);
  result.fitness = scene.empty() ? 0.0 : double(final_pass.inliers) / double(scene.size());
  result.rmse_mm = final_pass.inliers > 0 ? std::sqrt(final_pass.sum_r2 / final_pass.inliers) : 0.0;
  return result;
}

}  // namespace hipnav::registration
