// Rigid poses named dst_from_src: p_dst = dst_from_src * p_src. Millimetres and radians.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <iosfwd>
#include <vector>

namespace hipnav::geometry {

// A proper rigid transform (rotation + translation). Compose as a_from_c = a_from_b * b_from_c.
class Rigid3 {
 public:
  Rigid3() = default;  // identity
  // The quaternion is normalised; throws InvalidInput if it is zero or not finite, or the translation is not finite.
  Rigid3(const Eigen::Quaterniond& rotation, const Eigen::Vector3d& translation_mm);
  Rigid3(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation_mm);

  static Rigid3 identity() { return {}; }
  static Rigid3 translation(const Eigen::Vector3d& translation_mm);
  // Rotation vector (axis * angle, radians) and translation.
  static Rigid3 fromAxisAngle(const Eigen::Vector3d& rotation_vector_rad,
                              const Eigen::Vector3d& translation_mm = Eigen::Vector3d::Zero());
  // Homogeneous 4x4. Throws InvalidInput unless the upper 3x3 is a rotation (orthonormal, det +1, within
  // `tolerance`) and the last row is [0 0 0 1]; the rotation is re-orthonormalised.
  static Rigid3 fromMatrix(const Eigen::Matrix4d& matrix, double tolerance = 1e-6);
  // 16 numbers, row-major, as in the JSON files (same checks as fromMatrix).
  static Rigid3 fromRowMajor(const std::array<double, 16>& values, double tolerance = 1e-6);

  const Eigen::Quaterniond& rotation() const { return rotation_; }
  Eigen::Matrix3d rotationMatrix() const { return rotation_.toRotationMatrix(); }
  const Eigen::Vector3d& translation() const { return translation_; }
  Eigen::Matrix4d matrix() const;
  std::array<double, 16> rowMajor() const;
  // Rotation vector (axis * angle, angle in [0, pi]).
  Eigen::Vector3d rotationVector() const;
  double rotationAngle() const;  // radians, [0, pi]

  Rigid3 inverse() const;
  Rigid3 operator*(const Rigid3& rhs) const;
  // Maps a point (rotation and translation).
  Eigen::Vector3d operator*(const Eigen::Vector3d& point) const { return rotation_ * point + translation_; }
  // Maps a direction (rotation only).
  Eigen::Vector3d rotate(const Eigen::Vector3d& direction) const { return rotation_ * direction; }

  bool isApprox(const Rigid3& other, double rotation_tolerance_rad = 1e-9,
                double translation_tolerance_mm = 1e-9) const;

 private:
  Eigen::Quaterniond rotation_ = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation_ = Eigen::Vector3d::Zero();
};

// Angle of the relative rotation a^-1 b (radians, [0, pi]).
double rotationDistance(const Rigid3& a, const Rigid3& b);
// Distance between the translations (mm).
double translationDistance(const Rigid3& a, const Rigid3& b);

// Interpolates between two poses: slerp for the rotation (shortest arc), lerp for the translation.
// t = 0 gives a, t = 1 gives b; t outside [0, 1] extrapolates.
Rigid3 interpolate(const Rigid3& a, const Rigid3& b, double t);

// The mean of repeated measurements of one pose: the translations' mean and the rotations' normalised quaternion
// mean (each turned into the first one's hemisphere). Good for poses within a few degrees of each other.
// Throws InvalidInput when there are none.
Rigid3 meanPose(const std::vector<Rigid3>& poses);

std::ostream& operator<<(std::ostream& os, const Rigid3& pose);

}  // namespace hipnav::geometry
