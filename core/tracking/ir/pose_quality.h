// The predicted error of a rigid fit from the uncertainty of what was measured: each sphere centre's covariance,
// propagated through the least-squares fit to the pose (first order), scaled up when the fit's residuals say the
// centres were worse than their model, and read off at any point of the target (the plan's entry, a drill tip).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "geometry/rigid3.h"

namespace hipnav::tracking::ir {

// A pose's 6x6 covariance: the error of a target point q is e(q) = dw x (R q) + dv in the sensor frame, so dv is the
// error of the target's origin and dw the small rotation (radians), both in sensor axes. Order (dw, dv).
using PoseCovariance = Eigen::Matrix<double, 6, 6>;

// The 99 % bound on |e| for a Gaussian error of covariance C, k * sqrt(trace C): k = 2.576 holds for any shape (the
// one-dimensional error is the worst), and so the bound is conservative for a round one (1.94 would do there).
constexpr double kErrorBound99 = 2.576;

struct FitUncertainty {
  PoseCovariance covariance = PoseCovariance::Zero();
  double residual_scale = 1;  // >= 1: how much the residuals inflated the centres' model
};

// For the unweighted fit sensor_from_target of design points onto measured points (sensor frame) with the given
// per-point covariances. The residuals' sum of squares is compared with what the covariances predict for this
// many points (3N - 6 degrees of freedom; none for 3 points in the residual's own sense, so a 3-point fit is
// scaled only when its residual exceeds the prediction for the 3 that remain).
FitUncertainty fitUncertainty(const geometry::Rigid3& sensor_from_target, const std::vector<Eigen::Vector3d>& design,
                              const std::vector<Eigen::Vector3d>& measured, const std::vector<Eigen::Matrix3d>& covariances);

// The 3x3 covariance of target point `point_in_target` in the sensor frame.
Eigen::Matrix3d pointCovariance(const PoseCovariance& covariance, const geometry::Rigid3& sensor_from_target,
                                const Eigen::Vector3d& point_in_target);
// The 99 % bound on the error of that point (mm).
double predictedErrorMm(const PoseCovariance& covariance, const geometry::Rigid3& sensor_from_target,
                        const Eigen::Vector3d& point_in_target);
// The 99 % bound on the rotation error (degrees), and on the tilt of a target-frame axis (degrees).
double predictedRotationDeg(const PoseCovariance& covariance);
double predictedAxisDeg(const PoseCovariance& covariance, const geometry::Rigid3& sensor_from_target,
                        const Eigen::Vector3d& axis_in_target);

// A sphere centre's covariance from its spread along its viewing ray and across it (mm, 1 sigma).
Eigen::Matrix3d rayCovariance(const Eigen::Vector3d& ray, double along_sigma_mm, double across_sigma_mm);

}  // namespace hipnav::tracking::ir
