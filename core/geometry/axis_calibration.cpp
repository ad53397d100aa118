#include "geometry/axis_calibration.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <cmath>

#include "base/error.h"

namespace hipnav::geometry {

AxisCalibrationResult calibrateAxis(const std::vector<Rigid3>& poses, const Eigen::Vector3d& tip) {
  constexpr double kDeg = 180 / 3.14159265358979323846;
  if (poses.size() < 3) throw InvalidInput("axis calibration: " + std::to_string(poses.size()) + " poses, at least 3 needed");
  if (!(tip.norm() > 1)) throw InvalidInput("axis calibration: the tip is on the marker's origin: calibrate the pivot first");
  // Every relative rotation R0^T Ri (marker frame) turns about the bit's axis a: (R0^T Ri - I) a = 0. The axis is
  // the least-squares null vector over all of them.
  const Eigen::Matrix3d r0t = poses.front().rotation().toRotationMatrix().transpose();
  Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
  double spin = 0;
  for (const auto& p : poses) {
    if (!p.matrix().allFinite()) throw InvalidInput("axis calibration: a pose is not finite");
    const Eigen::Matrix3d d = r0t * p.rotation().toRotationMatrix() - Eigen::Matrix3d::Identity();
    normal += d.transpose() * d;
    spin = std::max(spin, Eigen::AngleAxisd(r0t * p.rotation().toRotationMatrix()).angle() * kDeg);
  }
  if (spin < 30) throw InvalidInput("axis calibration: the tool spun only " + std::to_string(spin) + " degrees, at least 30 needed");
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(normal);
  Eigen::Vector3d axis = eigen.eigenvectors().col(0).normalized();
  if (axis.dot(tip) < 0) axis = -axis;  // from the marker towards the tip
  AxisCalibrationResult result;
  result.axis_in_marker = axis;
  result.spin_deg = spin;
  // How much of each relative rotation is not about the axis.
  double sq = 0;
  for (const auto& p : poses) {
    const Eigen::AngleAxisd aa(r0t * p.rotation().toRotationMatrix());
    const Eigen::Vector3d rv = aa.angle() * aa.axis();
    sq += (rv - rv.dot(axis) * axis).squaredNorm();
  }
  result.off_axis_rms_deg = std::sqrt(sq / static_cast<double>(poses.size())) * kDeg;
  const Eigen::Vector3d x = axis.unitOrthogonal();
  Eigen::Matrix3d r;
  r << x, axis.cross(x), axis;
  result.marker_from_tool = Rigid3(r, tip);
  return result;
}

}  // namespace hipnav::geometry
