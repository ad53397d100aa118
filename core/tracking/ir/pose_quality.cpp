// First-order error propagation through the rigid fit (the linearised least-squares problem of the fit itself).
#include "tracking/ir/pose_quality.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "base/error.h"

namespace hipnav::tracking::ir {
namespace {

constexpr double kRadToDeg = 180 / 3.14159265358979323846;

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

// d e(q) / d(dw, dv) for e(q) = dw x (R q) + dv.
Eigen::Matrix<double, 3, 6> pointJacobian(const Eigen::Vector3d& rotated) {
  Eigen::Matrix<double, 3, 6> j;
  j << -skew(rotated), Eigen::Matrix3d::Identity();
  return j;
}

}  // namespace

FitUncertainty fitUncertainty(const geometry::Rigid3& sensor_from_target, const std::vector<Eigen::Vector3d>& design,
                              const std::vector<Eigen::Vector3d>& measured, const std::vector<Eigen::Matrix3d>& covariances) {
  const size_t n = design.size();
  if (n < 3 || measured.size() != n || covariances.size() != n) throw InvalidInput("fit uncertainty: need 3 or more matched points");
  const Eigen::Matrix3d rotation = sensor_from_target.rotation().toRotationMatrix();
  Eigen::MatrixXd jacobian(3 * n, 6), noise = Eigen::MatrixXd::Zero(3 * static_cast<Eigen::Index>(n), 3 * static_cast<Eigen::Index>(n));
  double residual_ssq = 0;
  for (size_t i = 0; i < n; ++i) {
    const auto row = 3 * static_cast<Eigen::Index>(i);
    jacobian.middleRows(row, 3) = pointJacobian(rotation * design[i]);
    noise.block(row, row, 3, 3) = covariances[i];
    residual_ssq += (sensor_from_target * design[i] - measured[i]).squaredNorm();
  }
  const Eigen::Matrix<double, 6, 6> normal = jacobian.transpose() * jacobian;
  const Eigen::LDLT<Eigen::Matrix<double, 6, 6>> solver(normal);
  const Eigen::MatrixXd gain = solver.solve(jacobian.transpose());  // 6 x 3n: the fit's linear map from noise to pose
  FitUncertainty out;
  out.covariance = gain * noise * gain.transpose();
  // Residuals r = (I - J gain) n: their expected sum of squares under the model, against the one observed.
  const Eigen::MatrixXd annihilator = Eigen::MatrixXd::Identity(3 * static_cast<Eigen::Index>(n), 3 * static_cast<Eigen::Index>(n)) - jacobian * gain;
  const double expected_ssq = (annihilator * noise * annihilator.transpose()).trace();
  if (expected_ssq > 0 && residual_ssq > expected_ssq) {
    const double variance_scale = residual_ssq / expected_ssq;
    out.covariance *= variance_scale;
    out.residual_scale = std::sqrt(variance_scale);
  }
  out.covariance = 0.5 * (out.covariance + out.covariance.transpose());
  return out;
}

Eigen::Matrix3d pointCovariance(const PoseCovariance& covariance, const geometry::Rigid3& sensor_from_target,
                                const Eigen::Vector3d& point_in_target) {
  const Eigen::Matrix<double, 3, 6> j = pointJacobian(sensor_from_target.rotate(point_in_target));
  return j * covariance * j.transpose();
}

double predictedErrorMm(const PoseCovariance& covariance, const geometry::Rigid3& sensor_from_target,
                        const Eigen::Vector3d& point_in_target) {
  return kErrorBound99 * std::sqrt(std::max(0.0, pointCovariance(covariance, sensor_from_target, point_in_target).trace()));
}

double predictedRotationDeg(const PoseCovariance& covariance) {
  return kErrorBound99 * std::sqrt(std::max(0.0, covariance.topLeftCorner<3, 3>().trace())) * kRadToDeg;
}

double predictedAxisDeg(const PoseCovariance& covariance, const geometry::Rigid3& sensor_from_target,
                        const Eigen::Vector3d& axis_in_target) {
  // A rotation about the axis itself does not tilt it: only the two components across it count.
  const Eigen::Vector3d axis = sensor_from_target.rotate(axis_in_target).normalized();
  const Eigen::Matrix3d across = Eigen::Matrix3d::Identity() - axis * axis.transpose();
  const Eigen::Matrix3d tilt = across * covariance.topLeftCorner<3, 3>() * across;
  return kErrorBound99 * std::sqrt(std::max(0.0, tilt.trace())) * kRadToDeg;
}

Eigen::Matrix3d rayCovariance(const Eigen::Vector3d& ray, double along_sigma_mm, double across_sigma_mm) {
  const Eigen::Vector3d z = ray.normalized();
  const double across2 = across_sigma_mm * across_sigma_mm, along2 = along_sigma_mm * along_sigma_mm;
  return across2 * Eigen::Matrix3d::Identity() + (along2 - across2) * z * z.transpose();
}

}  // namespace hipnav::tracking::ir
