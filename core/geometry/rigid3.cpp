// Rigid3 construction, validation and composition.
#include "geometry/rigid3.h"

#include <Eigen/SVD>
#include <cmath>
#include <limits>
#include <iomanip>
#include <ostream>
#include <sstream>

#include "base/error.h"

namespace hipnav::geometry {
namespace {

void requireFinite(const Eigen::Vector3d& translation_mm) {
  if (!translation_mm.allFinite()) throw InvalidInput("pose translation is not finite");
}

// Checks that r is a rotation within `tolerance` and returns the nearest exact rotation (SVD projection).
Eigen::Matrix3d checkedRotation(const Eigen::Matrix3d& r, double tolerance) {
  if (!r.allFinite()) throw InvalidInput("pose rotation has a non-finite value");
  const double orthonormality_error = (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (orthonormality_error > tolerance) {
    std::ostringstream os;
    os << "pose rotation is not orthonormal (max |R^T R - I| = " << orthonormality_error << ")";
    throw InvalidInput(os.str());
  }
  if (r.determinant() < 0) throw InvalidInput("pose rotation is a reflection (determinant -1)");
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(r, Eigen::ComputeFullU | Eigen::ComputeFullV);
  return svd.matrixU() * svd.matrixV().transpose();
}

}  // namespace

Rigid3::Rigid3(const Eigen::Quaterniond& rotation, const Eigen::Vector3d& translation_mm)
    : rotation_(rotation), translation_(translation_mm) {
  const double norm = rotation.norm();
  if (!std::isfinite(norm) || norm < 1e-12) throw InvalidInput("pose rotation quaternion is zero or not finite");
  // An already normalised quaternion is kept bit for bit (recordings round-trip exactly).
  if (std::abs(norm - 1.0) > 4 * std::numeric_limits<double>::epsilon()) rotation_.coeffs() /= norm;
  requireFinite(translation_mm);
}

Rigid3::Rigid3(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation_mm)
    : Rigid3(Eigen::Quaterniond(checkedRotation(rotation, 1e-6)), translation_mm) {}

Rigid3 Rigid3::translation(const Eigen::Vector3d& translation_mm) {
  return Rigid3(Eigen::Quaterniond::Identity(), translation_mm);
}

Rigid3 Rigid3::fromAxisAngle(const Eigen::Vector3d& rotation_vector_rad, const Eigen::Vector3d& translation_mm) {
  if (!rotation_vector_rad.allFinite()) throw InvalidInput("pose rotation vector is not finite");
  const double angle = rotation_vector_rad.norm();
  if (angle < 1e-300) return Rigid3(Eigen::Quaterniond::Identity(), translation_mm);
  return Rigid3(Eigen::Quaterniond(Eigen::AngleAxisd(angle, rotation_vector_rad / angle)), translation_mm);
}

Rigid3 Rigid3::fromMatrix(const Eigen::Matrix4d& matrix, double tolerance) {
  if (!matrix.allFinite()) throw InvalidInput("pose matrix has a non-finite value");
  const Eigen::RowVector4d last_row = matrix.row(3);
  if ((last_row - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > tolerance) {
    std::ostringstream os;
    os << "pose matrix last row is [" << last_row << "], expected [0 0 0 1]";
    throw InvalidInput(os.str());
  }
  const Eigen::Matrix3d r = checkedRotation(matrix.topLeftCorner<3, 3>(), tolerance);
  return Rigid3(Eigen::Quaterniond(r), matrix.topRightCorner<3, 1>());
}

Rigid3 Rigid3::fromRowMajor(const std::array<double, 16>& values, double tolerance) {
  return fromMatrix(Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(values.data()), tolerance);
}

Eigen::Matrix4d Rigid3::matrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = rotationMatrix();
  m.topRightCorner<3, 1>() = translation_;
  return m;
}

std::array<double, 16> Rigid3::rowMajor() const {
  std::array<double, 16> values{};
  Eigen::Map<Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(values.data()) = matrix();
  return values;
}

Eigen::Vector3d Rigid3::rotationVector() const {
  // atan2 of the vector and scalar parts is accurate at small and large angles alike.
  Eigen::Quaterniond q = rotation_;
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  const double sin_half = q.vec().norm();
  if (sin_half < 1e-300) return Eigen::Vector3d::Zero();
  const double angle = 2.0 * std::atan2(sin_half, q.w());
  return q.vec() / sin_half * angle;
}

double Rigid3::rotationAngle() const {
  return 2.0 * std::atan2(rotation_.vec().norm(), std::abs(rotation_.w()));
}

Rigid3 Rigid3::inverse() const {
  const Eigen::Quaterniond inverse_rotation = rotation_.conjugate();
  Rigid3 result;
  result.rotation_ = inverse_rotation;
  result.translation_ = -(inverse_rotation * translation_);
  return result;
}

Rigid3 Rigid3::operator*(const Rigid3& rhs) const {
  Rigid3 result;
  result.rotation_ = (rotation_ * rhs.rotation_).normalized();
  result.translation_ = rotation_ * rhs.translation_ + translation_;
  return result;
}

bool Rigid3::isApprox(const Rigid3& other, double rotation_tolerance_rad, double translation_tolerance_mm) const {
  return rotationDistance(*this, other) <= rotation_tolerance_rad &&
         translationDistance(*this, other) <= translation_tolerance_mm;
}

double rotationDistance(const Rigid3& a, const Rigid3& b) {
  return (a.inverse() * b).rotationAngle();
}

double translationDistance(const Rigid3& a, const Rigid3& b) {
  return (a.translation() - b.translation()).norm();
}

Rigid3 interpolate(const Rigid3& a, const Rigid3& b, double t) {
  // Eigen's slerp takes the shortest arc (it flips the sign of b when the dot product is negative).
  const Eigen::Quaterniond rotation = a.rotation().slerp(t, b.rotation());
  const Eigen::Vector3d translation = (1.0 - t) * a.translation() + t * b.translation();
  return Rigid3(rotation, translation);
}

Rigid3 meanPose(const std::vector<Rigid3>& poses) {
  if (poses.empty()) throw InvalidInput("mean pose: no poses");
  Eigen::Vector4d q_sum = Eigen::Vector4d::Zero();
  Eigen::Vector3d t_sum = Eigen::Vector3d::Zero();
  const Eigen::Vector4d first = poses.front().rotation().coeffs();
  for (const Rigid3& p : poses) {
    const Eigen::Vector4d q = p.rotation().coeffs();
    q_sum += q.dot(first) < 0 ? Eigen::Vector4d(-q) : q;  // q and -q are the same rotation
    t_sum += p.translation();
  }
  return Rigid3(Eigen::Quaterniond(q_sum), t_sum / static_cast<double>(poses.size()));
}

std::ostream& operator<<(std::ostream& os, const Rigid3& pose) {
  const Eigen::Vector3d rv = pose.rotationVector();
  const double angle_deg = rv.norm() * 180.0 / M_PI;
  const Eigen::Vector3d axis = rv.norm() > 0 ? Eigen::Vector3d(rv.normalized()) : Eigen::Vector3d::UnitZ();
  std::ostringstream text;  // formatted apart, so the caller's stream keeps its own precision and flags
  text << std::fixed << std::setprecision(4) << "Rigid3{t_mm=[" << pose.translation().transpose()
       << "], angle_deg=" << angle_deg << ", axis=[" << axis.transpose() << "]}";
  return os << text.str();
}

}  // namespace hipnav::geometry
