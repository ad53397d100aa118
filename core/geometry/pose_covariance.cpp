// First-order error propagation through the rigid fit (the linearised least-squares problem of the fit itself).
#include "geometry/pose_covariance.h"

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "base/error.h"

namespace hipnav::geometry {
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

constexpr double kNormal99 = 2.5758;      // two-sided 99 % of one normal variable
constexpr double kChi2Of3Dof99 = 11.345;  // 99 % of chi-square with 3 and 2 degrees of freedom
constexpr double kChi2Of2Dof99 = 9.2103;

template <int N>
double bound99(const Eigen::Matrix<double, N, N>& covariance, double chi2_99) {
  const Eigen::Matrix<double, N, N> c = 0.5 * (covariance + covariance.transpose());
  const double largest = Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, N, N>>(c, Eigen::EigenvaluesOnly).eigenvalues().maxCoeff();
  return std::min(kNormal99 * std::sqrt(std::max(0.0, c.trace())), std::sqrt(chi2_99 * std::max(0.0, largest)));
}

}  // namespace

double errorBound99(const Eigen::Matrix3d& covariance) { return bound99<3>(covariance, kChi2Of3Dof99); }
double errorBound99(const Eigen::Matrix2d& covariance) { return bound99<2>(covariance, kChi2Of2Dof99); }

PoseCovariance composeCovariance(const Rigid3& a_from_b, const PoseCovariance& a_from_b_covariance, const Rigid3& b_from_c,
                                 const PoseCovariance& b_from_c_covariance) {
  // a_from_b's error moves c's origin by its rotation about b's origin: a lever of R_ab t_bc.
  const Eigen::Matrix3d r = a_from_b.rotationMatrix();
  PoseCovariance outer = PoseCovariance::Identity();
  outer.bottomLeftCorner<3, 3>() = -skew(r * b_from_c.translation());
  // b_from_c's error, expressed in a's axes.
  PoseCovariance inner = PoseCovariance::Zero();
  inner.topLeftCorner<3, 3>() = inner.bottomRightCorner<3, 3>() = r;
  const PoseCovariance c = outer * a_from_b_covariance * outer.transpose() + inner * b_from_c_covariance * inner.transpose();
  return 0.5 * (c + c.transpose());
}

PoseCovariance inverseCovariance(const Rigid3& dst_from_src, const PoseCovariance& covariance) {
  // R' = R^T Exp(-dw) = Exp(-R^T dw) R^T and t' = -R'(t + dv): dw' = -R^T dw, dv' = -R^T ([t]x dw + dv).
  const Eigen::Matrix3d rt = dst_from_src.rotationMatrix().transpose();
  PoseCovariance j = PoseCovariance::Zero();
  j.topLeftCorner<3, 3>() = -rt;
  j.bottomLeftCorner<3, 3>() = -rt * skew(dst_from_src.translation());
  j.bottomRightCorner<3, 3>() = -rt;
  const PoseCovariance c = j * covariance * j.transpose();
  return 0.5 * (c + c.transpose());
}

Rigid3 perturbedPose(const Rigid3& nominal, const PoseError& error) {
  return Rigid3(Rigid3::fromAxisAngle(error.head<3>()).rotationMatrix() * nominal.rotationMatrix(), nominal.translation() + error.tail<3>());
}

PoseError poseError(const Rigid3& actual, const Rigid3& nominal) {
  PoseError e;
  e << Rigid3(actual.rotationMatrix() * nominal.rotationMatrix().transpose(), Eigen::Vector3d::Zero()).rotationVector(),
      actual.translation() - nominal.translation();
  return e;
}

PoseCovariance propagateCovariance(const std::function<Rigid3(const Rigid3&)>& f, const Rigid3& x, const PoseCovariance& covariance) {
  const Rigid3 y = f(x);
  PoseCovariance j;
  for (int axis = 0; axis < 6; ++axis) {
    const double h = axis < 3 ? 1e-6 : 1e-4;
    PoseError step = PoseError::Zero();
    step[axis] = h;
    j.col(axis) = (poseError(f(perturbedPose(x, step)), y) - poseError(f(perturbedPose(x, -step)), y)) / (2 * h);
  }
  const PoseCovariance c = j * covariance * j.transpose();
  return 0.5 * (c + c.transpose());
}

PoseCovariance isotropicCovariance(double sigma_deg, double sigma_mm) {
  const double rad = sigma_deg / kRadToDeg;
  PoseCovariance c = PoseCovariance::Zero();
  c.diagonal() << rad * rad, rad * rad, rad * rad, sigma_mm * sigma_mm, sigma_mm * sigma_mm, sigma_mm * sigma_mm;
  return c;
}

PoseCovariance CalibrationSigma::covariance(const Rigid3& dst_from_src) const {
  // e(q) = dw x R (q - c) + dv_c: the origin's error dv = dv_c + (R c) x dw, correlated with dw.
  PoseCovariance about = PoseCovariance::Identity();
  about.bottomLeftCorner<3, 3>() = skew(dst_from_src.rotationMatrix() * about_mm);
  const PoseCovariance c = about * isotropicCovariance(deg, mm) * about.transpose();
  return 0.5 * (c + c.transpose());
}

CalibrationSigma CalibrationSigma::combinedWith(const CalibrationSigma& other) const {
  return {std::hypot(mm, other.mm), std::hypot(deg, other.deg)};
}

FitUncertainty fitUncertainty(const Rigid3& sensor_from_target, const std::vector<Eigen::Vector3d>& design,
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

Eigen::Matrix3d pointCovariance(const PoseCovariance& covariance, const Rigid3& sensor_from_target,
                                const Eigen::Vector3d& point_in_target) {
  const Eigen::Matrix<double, 3, 6> j = pointJacobian(sensor_from_target.rotate(point_in_target));
  return j * covariance * j.transpose();
}

double predictedErrorMm(const PoseCovariance& covariance, const Rigid3& sensor_from_target,
                        const Eigen::Vector3d& point_in_target) {
  return errorBound99(pointCovariance(covariance, sensor_from_target, point_in_target));
}

double predictedRotationDeg(const PoseCovariance& covariance) {
  return errorBound99(Eigen::Matrix3d(covariance.topLeftCorner<3, 3>())) * kRadToDeg;
}

double predictedAxisDeg(const PoseCovariance& covariance, const Rigid3& sensor_from_target,
                        const Eigen::Vector3d& axis_in_target) {
  // A rotation about the axis itself does not tilt it: only the two components across it count.
  const Eigen::Vector3d axis = sensor_from_target.rotate(axis_in_target).normalized();
  Eigen::Matrix<double, 3, 2> across;  // two directions perpendicular to the axis
  across.col(0) = axis.unitOrthogonal();
  across.col(1) = axis.cross(across.col(0));
  const Eigen::Matrix2d tilt = across.transpose() * covariance.topLeftCorner<3, 3>() * across;
  return errorBound99(tilt) * kRadToDeg;
}

Eigen::Matrix3d rayCovariance(const Eigen::Vector3d& ray, double along_sigma_mm, double across_sigma_mm) {
  const Eigen::Vector3d z = ray.normalized();
  const double across2 = across_sigma_mm * across_sigma_mm, along2 = along_sigma_mm * along_sigma_mm;
  return across2 * Eigen::Matrix3d::Identity() + (along2 - across2) * z * z.transpose();
}

}  // namespace hipnav::geometry
