// Pose covariances through chains and inverses, checked against Monte Carlo: perturb each pose by draws from its
// covariance, compose the perturbed poses, and compare the spread of the result with the propagated covariance.
#include "geometry/pose_covariance.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <random>

#include "geometry/frame_graph.h"
#include "support/pose_matchers.h"

namespace hipnav::geometry {
namespace {

using hipnav::testing::randomPose;

// A random covariance: sigma about 0.5 deg and 0.5 mm with correlations.
PoseCovariance randomCovariance(std::mt19937_64& rng) {
  std::normal_distribution<double> g(0, 1);
  Eigen::Matrix<double, 6, 6> a;
  for (int i = 0; i < 36; ++i) a(i / 6, i % 6) = g(rng);
  Eigen::Matrix<double, 6, 1> scale;
  scale << 0.01, 0.01, 0.01, 0.5, 0.5, 0.5;
  return scale.asDiagonal() * (a * a.transpose() / 6) * scale.asDiagonal();
}

// dst_from_src perturbed as the convention says: R' = Exp(dw) R, t' = t + dv.
Rigid3 perturbed(const Rigid3& pose, const Eigen::LLT<PoseCovariance>& factor, std::mt19937_64& rng) {
  std::normal_distribution<double> g(0, 1);
  Eigen::Matrix<double, 6, 1> z;
  for (int i = 0; i < 6; ++i) z[i] = g(rng);
  return perturbedPose(pose, factor.matrixL() * z);
}

Eigen::Matrix<double, 6, 1> errorOf(const Rigid3& actual, const Rigid3& nominal) { return poseError(actual, nominal); }

// Every entry within `tolerance` of the larger diagonal scale of the two.
void expectClose(const PoseCovariance& empirical, const PoseCovariance& predicted, double tolerance) {
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) {
      const double scale = std::sqrt(predicted(i, i) * predicted(j, j));
      EXPECT_NEAR(empirical(i, j), predicted(i, j), tolerance * scale) << "entry (" << i << ", " << j << ")";
    }
}

PoseCovariance sampleCovariance(const std::vector<Eigen::Matrix<double, 6, 1>>& errors) {
  PoseCovariance c = PoseCovariance::Zero();
  for (const auto& e : errors) c += e * e.transpose();
  return c / static_cast<double>(errors.size());
}

TEST(PoseCovariance, AChainAndAnInverseMatchMonteCarlo) {
  std::mt19937_64 rng(5);
  for (int trial = 0; trial < 5; ++trial) {
    const Rigid3 a_from_b = randomPose(rng, 300), c_from_b = randomPose(rng, 300);
    const PoseCovariance ca = randomCovariance(rng), cc = randomCovariance(rng);
    const Eigen::LLT<PoseCovariance> fa(ca), fc(cc);
    // a_from_c = a_from_b * inverse(c_from_b).
    const Rigid3 nominal = a_from_b * c_from_b.inverse();
    const PoseCovariance predicted = composeCovariance(a_from_b, ca, c_from_b.inverse(), inverseCovariance(c_from_b, cc));
    std::vector<Eigen::Matrix<double, 6, 1>> errors;
    for (int i = 0; i < 40000; ++i) errors.push_back(errorOf(perturbed(a_from_b, fa, rng) * perturbed(c_from_b, fc, rng).inverse(), nominal));
    expectClose(sampleCovariance(errors), predicted, 0.05);
  }
}

// A calibration's error about a point c of its source frame: poses drawn as the model says (a rotation turning about
// c, a translation error at c), not through the formula; their spread in the origin's convention matches it, and
// the error at c stays the translation's sigma while the origin's grows with the lever.
TEST(PoseCovariance, ACalibrationSigmaAboutAPointMatchesMonteCarlo) {
  std::mt19937_64 rng(9);
  std::normal_distribution<double> g(0, 1);
  const Rigid3 dst_from_src = randomPose(rng, 50);
  const Eigen::Vector3d c(20, -30, 670);
  const CalibrationSigma sigma(0.2, 0.1, c, "holo_from_tof");
  const double rad = 0.1 * M_PI / 180;
  std::vector<Eigen::Matrix<double, 6, 1>> errors;
  double at_c_ssq = 0, at_origin_ssq = 0;
  const int n = 40000;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d dw = rad * Eigen::Vector3d(g(rng), g(rng), g(rng)), dv_c = 0.2 * Eigen::Vector3d(g(rng), g(rng), g(rng));
    const Eigen::Matrix3d r = Eigen::AngleAxisd(dw.norm(), dw.normalized()).toRotationMatrix() * dst_from_src.rotationMatrix();
    const Eigen::Vector3d c_moved = dst_from_src * c + dv_c;  // where c lands: only the translation's error
    const Rigid3 drawn(r, c_moved - r * c);
    errors.push_back(errorOf(drawn, dst_from_src));
    at_c_ssq += (drawn * c - dst_from_src * c).squaredNorm();
    at_origin_ssq += (drawn.translation() - dst_from_src.translation()).squaredNorm();
  }
  expectClose(sampleCovariance(errors), sigma.covariance(dst_from_src), 0.05);
  EXPECT_NEAR(std::sqrt(at_c_ssq / n), 0.2 * std::sqrt(3.0), 0.01);
  EXPECT_NEAR(std::sqrt(at_origin_ssq / n), std::sqrt(3 * 0.04 + 2 * std::pow(rad * c.norm(), 2)), 0.05);
  // About the origin: the isotropic covariance.
  EXPECT_TRUE(CalibrationSigma(0.2, 0.1).covariance(dst_from_src).isApprox(isotropicCovariance(0.1, 0.2)));
}

// An input that appears twice: a camera's motion inv(B0 X) B X seen through an uncertain hand-eye X. Its error
// cancels when the camera has not moved and grows with the motion.
TEST(PoseCovariance, PropagationThroughAFunctionMatchesMonteCarloAndCancelsARepeatedInput) {
  std::mt19937_64 rng(12);
  const Rigid3 x = randomPose(rng, 100), b0 = randomPose(rng, 500);
  const PoseCovariance cx = randomCovariance(rng);
  for (const Rigid3 b : {b0, b0 * Rigid3::fromAxisAngle({0.3, -0.2, 0.1}, {50, 20, -30})}) {
    auto motion = [&](const Rigid3& hand_eye) { return (b0 * hand_eye).inverse() * b * hand_eye; };
    const PoseCovariance predicted = propagateCovariance(motion, x, cx);
    const Eigen::LLT<PoseCovariance> f(cx);
    std::vector<Eigen::Matrix<double, 6, 1>> errors;
    for (int i = 0; i < 20000; ++i) errors.push_back(errorOf(motion(perturbed(x, f, rng)), motion(x)));
    if (b.isApprox(b0)) {
      EXPECT_LT(predicted.norm(), 1e-9);
      EXPECT_LT(sampleCovariance(errors).norm(), 1e-12);
    } else {
      expectClose(sampleCovariance(errors), predicted, 0.06);
    }
  }
}

TEST(PoseCovariance, TheFrameGraphCarriesItAlongThePathAndDropsItWhereAnEdgeHasNone) {
  std::mt19937_64 rng(8);
  const Rigid3 anchor_from_target = randomPose(rng), target_from_femur = randomPose(rng, 100), anchor_from_cube = randomPose(rng);
  const PoseCovariance c1 = randomCovariance(rng), c2 = randomCovariance(rng), c3 = randomCovariance(rng);
  FrameGraph graph;
  graph.setTransform("anchor", "target", anchor_from_target, TimePoint{}, c1);
  graph.setStaticTransform("target", "femur", target_from_femur, c2);
  graph.setTransform("anchor", "cube", anchor_from_cube, TimePoint{}, c3);
  const FrameLookup lookup = graph.resolve("femur", "cube");
  ASSERT_TRUE(lookup.ok() && lookup.covariance);
  const Eigen::LLT<PoseCovariance> f1(c1), f2(c2), f3(c3);
  std::vector<Eigen::Matrix<double, 6, 1>> errors;
  for (int i = 0; i < 40000; ++i) {
    const Rigid3 femur_from_cube = (perturbed(anchor_from_target, f1, rng) * perturbed(target_from_femur, f2, rng)).inverse() *
                                   perturbed(anchor_from_cube, f3, rng);
    errors.push_back(errorOf(femur_from_cube, lookup.dst_from_src));
  }
  expectClose(sampleCovariance(errors), *lookup.covariance, 0.05);

  graph.setTransform("anchor", "cube", anchor_from_cube, TimePoint{});  // replaced by one of unknown error
  EXPECT_FALSE(graph.resolve("femur", "cube").covariance);
  EXPECT_TRUE(graph.resolve("femur", "anchor").covariance);
}

TEST(PoseCovariance, TheBoundHolds99PercentForAnyShapeAndIsExactForTheExtremes) {
  std::mt19937_64 rng(9);
  std::normal_distribution<double> g(0, 1);
  auto coverage = [&](const Eigen::Matrix3d& c, double bound) {
    const Eigen::LLT<Eigen::Matrix3d> f(c);
    int within = 0;
    const int n = 100000;
    for (int i = 0; i < n; ++i) within += (f.matrixL() * Eigen::Vector3d(g(rng), g(rng), g(rng))).norm() <= bound;
    return double(within) / n;
  };
  // A round error and a nearly one-dimensional one: the bound is the exact 99 % there (within sampling).
  EXPECT_NEAR(coverage(Eigen::Matrix3d::Identity(), errorBound99(Eigen::Matrix3d(Eigen::Matrix3d::Identity()))), 0.99, 0.0015);
  const Eigen::Matrix3d needle = Eigen::Vector3d(1, 1e-6, 1e-6).asDiagonal();
  EXPECT_NEAR(coverage(needle, errorBound99(needle)), 0.99, 0.0015);
  // Flat and random shapes in between: never below 99 %.
  for (int trial = 0; trial < 10; ++trial) {
    const Rigid3 pose = randomPose(rng);
    const Eigen::Matrix3d c = pointCovariance(randomCovariance(rng), pose, Eigen::Vector3d(40, -80, 120));
    EXPECT_GE(coverage(c, errorBound99(c)), 0.9885) << trial;
  }
  const Eigen::Matrix3d flat = Eigen::Vector3d(1, 1, 1e-6).asDiagonal();
  EXPECT_GE(coverage(flat, errorBound99(flat)), 0.9885);
  const Eigen::Matrix2d tilt = Eigen::Vector2d(1, 0.3).asDiagonal();
  const Eigen::LLT<Eigen::Matrix2d> ft(tilt);
  int within = 0;
  for (int i = 0; i < 100000; ++i) within += (ft.matrixL() * Eigen::Vector2d(g(rng), g(rng))).norm() <= errorBound99(tilt);
  EXPECT_GE(within, 98850);
}

}  // namespace
}  // namespace hipnav::geometry
