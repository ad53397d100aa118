#include "geometry/axis_calibration.h"

#include <Eigen/SVD>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "base/error.h"

namespace hipnav::geometry {

AxisCalibrationResult calibrateAxis(const std::vector<Rigid3>& poses, const Eigen::Vector3d& tip) {
  constexpr double kDeg = 180 / 3.14159265358979323846;
  if (poses.size() < 3) throw InvalidInput("axis calibration: " + std::to_string(poses.size()) + " poses, at least 3 needed");
  if (!(tip.norm() > 1)) throw InvalidInput("axis calibration: the tip is on the marker's origin: calibrate the pivot first");
  // Spun about its bit, every pose maps the bit's axis a (marker frame) onto one direction w (tracker frame):
  // R_i a = w. Least squares over all poses at once, sum |R_i a - w|^2 = 2n - 2 w' M a with M = sum R_i, is
  // smallest for a = M's top right singular vector. No pose serves as a reference, so none biases the result.
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (const auto& p : poses) {
    if (!p.matrix().allFinite()) throw InvalidInput("axis calibration: a pose is not finite");
    sum += p.rotation().toRotationMatrix();
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(sum, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Vector3d axis = svd.matrixV().col(0).normalized();
  if (axis.dot(tip) < 0) axis = -axis;  // from the marker towards the tip
  Eigen::Vector3d world_axis = Eigen::Vector3d::Zero();
  for (const auto& p : poses) world_axis += p.rotate(axis);
  world_axis.normalize();
  // The spin seen (the widest turn about the axis between any pose and the first) and how far the axis wobbled.
  const Eigen::Matrix3d r0t = poses.front().rotation().toRotationMatrix().transpose();
  double spin = 0, sq = 0;
  for (const auto& p : poses) {
    const Eigen::AngleAxisd aa(r0t * p.rotation().toRotationMatrix());
    spin = std::max(spin, std::abs(aa.angle() * aa.axis().dot(axis)) * kDeg);
    sq += std::pow(std::atan2(p.rotate(axis).cross(world_axis).norm(), p.rotate(axis).dot(world_axis)), 2);
  }
  if (spin < 30) throw InvalidInput("axis calibration: the tool spun only " + std::to_string(spin) + " degrees, at least 30 needed");
  AxisCalibrationResult result;
  result.axis_in_marker = axis;
  result.spin_deg = spin;
  result.off_axis_rms_deg = std::sqrt(sq / static_cast<double>(poses.size())) * kDeg;
  const Eigen::Vector3d x = axis.unitOrthogonal();
  Eigen::Matrix3d r;
  r << x, axis.cross(x), axis;
  result.marker_from_tool = Rigid3(r, tip);
  return result;
}

}  // namespace hipnav::geometry
