#include "geometry/pivot_calibration.h"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "base/error.h"

namespace hipnav::geometry {

void PivotCalibrationOptions::validate() const {
  if (min_poses < 3) throw InvalidInput("pivot calibration: min_poses must be >= 3");
  if (!(min_rotation_deg > 0 && min_rotation_deg < 90)) throw InvalidInput("pivot calibration: min_rotation_deg must be in (0, 90)");
  if (!(min_second_axis_deg >= 0)) throw InvalidInput("pivot calibration: min_second_axis_deg must be >= 0");
  if (!(outlier_factor == 0 || outlier_factor >= 1)) throw InvalidInput("pivot calibration: outlier_factor must be 0 or >= 1");
}

PivotCalibrationResult calibratePivot(const std::vector<Rigid3>& poses, const PivotCalibrationOptions& options) {
  options.validate();
  const int n = static_cast<int>(poses.size());
  if (n < options.min_poses)
    throw InvalidInput("pivot calibration: " + std::to_string(n) + " poses, at least " + std::to_string(options.min_poses) + " needed");
  for (const auto& p : poses)
    if (!p.matrix().allFinite()) throw InvalidInput("pivot calibration: a pose is not finite");
  // The spread of orientations: the largest angle from the (chordal) mean rotation.
  Eigen::Vector4d sum = Eigen::Vector4d::Zero();
  const Eigen::Quaterniond first = poses.front().rotation();
  for (const auto& p : poses) {
    Eigen::Quaterniond q = p.rotation();
    if (q.coeffs().dot(first.coeffs()) < 0) q.coeffs() *= -1;  // one hemisphere
    sum += q.coeffs();
  }
  const Eigen::Quaterniond mean(Eigen::Vector4d(sum.normalized()));
  double spread = 0;
  for (const auto& p : poses) spread = std::max(spread, mean.angularDistance(p.rotation()) * 180 / 3.14159265358979323846);
  if (spread < options.min_rotation_deg)
    throw InvalidInput("pivot calibration: the marker turned only " + std::to_string(spread) + " degrees, at least " +
                       std::to_string(options.min_rotation_deg) + " needed (swing the tool about its tip)");
  // The orientations as rotation vectors about the mean: a spread along one direction only is a turn about one line.
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& p : poses) {
    const Eigen::AngleAxisd turn(mean.inverse() * p.rotation());
    const Eigen::Vector3d v = turn.angle() * 180 / 3.14159265358979323846 * turn.axis();
    scatter += v * v.transpose() / n;
  }
  const double second_axis = std::sqrt(std::max(0.0, Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter).eigenvalues()(1)));
  if (second_axis < options.min_second_axis_deg)
    throw InvalidInput("pivot calibration: the marker turned about one line only (" + std::to_string(second_axis) +
                       " degrees RMS about a second axis, at least " + std::to_string(options.min_second_axis_deg) +
                       " needed): swing the tool in a cone about its tip");
  // [R_i  -I] [tip; pivot] = -t_i, stacked.
  Eigen::MatrixXd a(3 * n, 6);
  Eigen::VectorXd b(3 * n);
  for (int i = 0; i < n; ++i) {
    a.block<3, 3>(3 * i, 0) = poses[static_cast<size_t>(i)].rotation().toRotationMatrix();
    a.block<3, 3>(3 * i, 3) = -Eigen::Matrix3d::Identity();
    b.segment<3>(3 * i) = -poses[static_cast<size_t>(i)].translation();
  }
  const Eigen::VectorXd x = a.colPivHouseholderQr().solve(b);
  PivotCalibrationResult result;
  result.tip_in_marker_mm = x.head<3>();
  result.pivot_in_tracker_mm = x.tail<3>();
  result.poses = n;
  result.rotation_spread_deg = spread;
  result.second_axis_spread_deg = second_axis;
  double sq = 0;
  for (const auto& p : poses) {
    const double r = (p * result.tip_in_marker_mm - result.pivot_in_tracker_mm).norm();
    sq += r * r;
    result.max_residual_mm = std::max(result.max_residual_mm, r);
  }
  result.rms_mm = std::sqrt(sq / n);
  if (options.outlier_factor > 0) {
    std::vector<double> residuals;
    for (const auto& p : poses) residuals.push_back((p * result.tip_in_marker_mm - result.pivot_in_tracker_mm).norm());
    std::vector<double> sorted = residuals;
    std::nth_element(sorted.begin(), sorted.begin() + n / 2, sorted.end());
    const double limit = std::max(options.outlier_factor * sorted[static_cast<size_t>(n / 2)], 0.5);
    std::vector<Rigid3> inliers;
    for (int i = 0; i < n; ++i)
      if (residuals[static_cast<size_t>(i)] <= limit) inliers.push_back(poses[static_cast<size_t>(i)]);
    if (static_cast<int>(inliers.size()) < n && static_cast<int>(inliers.size()) >= options.min_poses) {
      PivotCalibrationOptions once = options;
      once.outlier_factor = 0;
      try {
        PivotCalibrationResult refit = calibratePivot(inliers, once);
        refit.rejected = n - refit.poses;
        return refit;
      } catch (const InvalidInput&) {
        // The inliers alone turn too little: keep the fit over every pose.
      }
    }
  }
  return result;
}

}  // namespace hipnav::geometry
