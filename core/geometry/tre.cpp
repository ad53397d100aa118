// Predicted and simulated target registration error.
#include "geometry/tre.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <random>

#include "base/error.h"
#include "geometry/paired_point.h"

namespace hipnav::geometry {

double predictedTre(const std::vector<Eigen::Vector3d>& fiducials, const Eigen::Vector3d& target, double fle_rms_mm) {
  const size_t n = fiducials.size();
  if (n < 3) throw InvalidInput("TRE: " + std::to_string(n) + " fiducials, at least 3 needed");
  if (!(fle_rms_mm >= 0)) throw InvalidInput("TRE: the fiducial localisation error must be >= 0");
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& f : fiducials) mean += f;
  mean /= static_cast<double>(n);
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& f : fiducials) scatter += (f - mean) * (f - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(scatter);
  double sum = 0;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d axis = eigen.eigenvectors().col(k);
    // Squared distances from the axis k through the centroid: |p|^2 - (p . axis)^2.
    double f2 = 0;
    for (const auto& f : fiducials) {
      const Eigen::Vector3d p = f - mean;
      f2 += p.squaredNorm() - std::pow(p.dot(axis), 2);
    }
    f2 /= static_cast<double>(n);
    if (f2 < 1e-9) throw InvalidInput("TRE: the fiducials are collinear");
    const Eigen::Vector3d t = target - mean;
    sum += (t.squaredNorm() - std::pow(t.dot(axis), 2)) / f2;
  }
  return std::sqrt(fle_rms_mm * fle_rms_mm / static_cast<double>(n) * (1 + sum / 3));
}

double simulatedTre(const std::vector<Eigen::Vector3d>& fiducials, const Eigen::Vector3d& target, double fle_rms_mm,
                    int trials, std::uint64_t seed) {
  if (trials < 1) throw InvalidInput("TRE: at least one trial");
  if (!(fle_rms_mm >= 0)) throw InvalidInput("TRE: the fiducial localisation error must be >= 0");
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0, fle_rms_mm / std::sqrt(3.0));
  double ss = 0;
  std::vector<Eigen::Vector3d> measured(fiducials.size());
  for (int trial = 0; trial < trials; ++trial) {
    for (size_t i = 0; i < fiducials.size(); ++i) measured[i] = fiducials[i] + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    const PairedPointResult r = registerPairedPoints(measured, fiducials);  // maps the measured onto the model
    ss += (r.fixed_from_moving * target - target).squaredNorm();
  }
  return std::sqrt(ss / trials);
}

}  // namespace hipnav::geometry
