// The uncertainty of a rigid pose and what it predicts: a fit's covariance from the uncertainty of what was measured
// (each point's covariance propagated through the least-squares fit, first order, scaled up when the residuals say
// the points were worse than their model), carried through chains of poses, and read off at any point (the plan's
// entry, a drill tip) as a 99 % bound.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

#include "geometry/rigid3.h"

namespace hipnav::geometry {

// The 6x6 covariance of a pose dst_from_src: the error of a point q of src is e(q) = dw x (R q) + dv in dst, so dv
// is the error of src's origin and dw the small rotation (radians), both in dst axes. Order (dw, dv).
using PoseCovariance = Eigen::Matrix<double, 6, 6>;

// Independent errors through a_from_c = a_from_b * b_from_c (first order).
PoseCovariance composeCovariance(const Rigid3& a_from_b, const PoseCovariance& a_from_b_covariance,
                                 const Rigid3& b_from_c, const PoseCovariance& b_from_c_covariance);
// The covariance of dst_from_src.inverse().
PoseCovariance inverseCovariance(const Rigid3& dst_from_src, const PoseCovariance& covariance);
// A pose moved by an error (dw, dv) in the convention: R' = Exp(dw) R, t' = t + dv; and the error of `actual` about
// `nominal` (its inverse, to first order).
using PoseError = Eigen::Matrix<double, 6, 1>;
Rigid3 perturbedPose(const Rigid3& nominal, const PoseError& error);
PoseError poseError(const Rigid3& actual, const Rigid3& nominal);
// J C J^T for y = f(x) about x, J by central differences in the convention (steps 1e-6 rad, 1e-4 mm): for a chain
// whose inputs appear more than once (their errors then cancel in part), where composeCovariance cannot be used.
PoseCovariance propagateCovariance(const std::function<Rigid3(const Rigid3&)>& f, const Rigid3& x, const PoseCovariance& covariance);
// Independent, isotropic errors of 1 sigma in rotation (degrees) and in src's origin (mm).
PoseCovariance isotropicCovariance(double sigma_deg, double sigma_mm);
// A calibrated transform's error as a calibration reports it or a device's specification states it: 1 sigma per
// axis of its small rotation (degrees) and of its translation (mm), independent, the translation's at `about_mm`
// (a point of the transform's source frame; the origin by default). A calibration from a tool shown at one place
// trades rotation for translation there: its error is small at that point and grows with the distance from it.
// `relative_to`: the transform it was calibrated against (its error is then relative to that one's), or empty.
struct CalibrationSigma {
  CalibrationSigma() = default;
  CalibrationSigma(double mm_, double deg_, Eigen::Vector3d about = Eigen::Vector3d::Zero(), std::string relative = {})
      : mm(mm_), deg(deg_), about_mm(std::move(about)), relative_to(std::move(relative)) {}
  double mm = 0;
  double deg = 0;
  Eigen::Vector3d about_mm = Eigen::Vector3d::Zero();
  std::string relative_to;
  // Of dst_from_src in the PoseCovariance convention (the rotation turning about `about_mm`).
  PoseCovariance covariance(const Rigid3& dst_from_src) const;
  // Of the relative transform between two independently calibrated ones (e.g. pv to IR sensor through the headset).
  CalibrationSigma combinedWith(const CalibrationSigma& other) const;
};

// The 99 % bound on |e| for a zero-mean Gaussian error of covariance C (3x3, or 2x2 for an axis's tilt): the smaller
// of two bounds that hold for any shape, 2.576 sqrt(trace C) (exact for a one-dimensional error, the worst shape for
// a given trace) and sqrt(chi2_n(99 %) lambda_max) (exact for a round one: |e|^2 <= lambda_max |z|^2).
double errorBound99(const Eigen::Matrix3d& covariance);
double errorBound99(const Eigen::Matrix2d& covariance);

struct FitUncertainty {
  PoseCovariance covariance = PoseCovariance::Zero();
  double residual_scale = 1;  // >= 1: how much the residuals inflated the centres' model
};

// For the unweighted fit sensor_from_target of design points onto measured points (sensor frame) with the given
// per-point covariances. The residuals' sum of squares is compared with what the covariances predict for this
// many points (3N - 6 degrees of freedom; none for 3 points in the residual's own sense, so a 3-point fit is
// scaled only when its residual exceeds the prediction for the 3 that remain).
FitUncertainty fitUncertainty(const Rigid3& sensor_from_target, const std::vector<Eigen::Vector3d>& design,
                              const std::vector<Eigen::Vector3d>& measured, const std::vector<Eigen::Matrix3d>& covariances);

// The 3x3 covariance of target point `point_in_target` in the sensor frame.
Eigen::Matrix3d pointCovariance(const PoseCovariance& covariance, const Rigid3& sensor_from_target,
                                const Eigen::Vector3d& point_in_target);
// The 99 % bound on the error of that point (mm).
double predictedErrorMm(const PoseCovariance& covariance, const Rigid3& sensor_from_target,
                        const Eigen::Vector3d& point_in_target);
// The 99 % bound on the rotation error (degrees), and on the tilt of a target-frame axis (degrees).
double predictedRotationDeg(const PoseCovariance& covariance);
double predictedAxisDeg(const PoseCovariance& covariance, const Rigid3& sensor_from_target,
                        const Eigen::Vector3d& axis_in_target);

// A sphere centre's covariance from its spread along its viewing ray and across it (mm, 1 sigma).
Eigen::Matrix3d rayCovariance(const Eigen::Vector3d& ray, double along_sigma_mm, double across_sigma_mm);

}  // namespace hipnav::geometry
