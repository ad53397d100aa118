// Predicted target registration error of a paired-point registration (Fitzpatrick, West & Maurer, IEEE TMI 1998):
//   TRE^2(r) = FLE^2 / N * (1 + 1/3 * sum_k d_k^2 / f_k^2)
// with N fiducials, FLE the RMS (3-D) fiducial localisation error, d_k the target's distance from the k-th
// principal axis of the fiducial configuration and f_k the RMS distance of the fiducials from that axis.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace hipnav::geometry {

// RMS (3-D) TRE expected at `target`. Throws InvalidInput for fewer than 3 fiducials, collinear ones, or a
// negative FLE.
double predictedTre(const std::vector<Eigen::Vector3d>& fiducials, const Eigen::Vector3d& target, double fle_rms_mm);

// The same by simulation: each trial perturbs the fiducials by isotropic Gaussian noise of RMS `fle_rms_mm`,
// registers them back (registerPairedPoints) and measures the target's displacement; returns the RMS over trials.
double simulatedTre(const std::vector<Eigen::Vector3d>& fiducials, const Eigen::Vector3d& target, double fle_rms_mm,
                    int trials, std::uint64_t seed);

}  // namespace hipnav::geometry
