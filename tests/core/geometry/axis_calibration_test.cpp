#include "geometry/axis_calibration.h"

#include <gtest/gtest.h>

#include <random>

#include "base/error.h"

namespace hipnav::geometry {
namespace {

TEST(AxisCalibration, FindsTheSpinAxisAndBuildsTheToolFrame) {
  const Eigen::Vector3d tip(5, 60, 150);
  const Eigen::Vector3d axis = Eigen::Vector3d(0.02, 0.4, 1).normalized();  // in the marker frame
  const Rigid3 tracker_from_marker0 = Rigid3::fromAxisAngle(Eigen::Vector3d(0.3, -1.0, 0.4), {100, -50, -1800});
  std::mt19937_64 rng(3);
  std::normal_distribution<double> wobble(0, 0.002);  // rad
  std::vector<Rigid3> poses;
  for (int i = 0; i < 40; ++i) {
    const double angle = 0.05 * i;  // up to 112 degrees
    const Eigen::Vector3d noise(wobble(rng), wobble(rng), wobble(rng));
    // Spinning about the bit through the tip: marker0_from_marker = a rotation about the axis through the tip.
    const Rigid3 spin = Rigid3::translation(tip) * Rigid3::fromAxisAngle(angle * axis + noise) * Rigid3::translation(-tip);
    poses.push_back(tracker_from_marker0 * spin);
  }
  const AxisCalibrationResult r = calibrateAxis(poses, tip);
  EXPECT_GT(r.axis_in_marker.dot(axis), std::cos(0.5 * 3.14159265358979 / 180));  // within 0.5 degrees
  EXPECT_GT(r.spin_deg, 100);
  EXPECT_LT(r.off_axis_rms_deg, 0.5);
  EXPECT_TRUE(r.marker_from_tool.translation().isApprox(tip));
  EXPECT_TRUE(r.marker_from_tool.rotate(Eigen::Vector3d::UnitZ()).isApprox(r.axis_in_marker, 1e-12));
  // The sign: from the marker towards the tip, whichever way it spun (the poses backwards spin the other way).
  const AxisCalibrationResult backwards = calibrateAxis(std::vector<Rigid3>(poses.rbegin(), poses.rend()), tip);
  EXPECT_GT(backwards.axis_in_marker.dot(tip), 0);
  EXPECT_GT(backwards.axis_in_marker.dot(axis), std::cos(0.5 * 3.14159265358979 / 180));
}

TEST(AxisCalibration, RefusesTooLittleSpin) {
  const Rigid3 pose = Rigid3::translation({0, 0, -1000});
  std::vector<Rigid3> poses = {pose, pose * Rigid3::fromAxisAngle({0, 0, 0.1}), pose * Rigid3::fromAxisAngle({0, 0, 0.2})};
  EXPECT_THROW(calibrateAxis(poses, {0, 0, 100}), InvalidInput);
  EXPECT_THROW(calibrateAxis({pose, pose}, {0, 0, 100}), InvalidInput);
  poses.push_back(pose * Rigid3::fromAxisAngle({0, 0, 1.0}));
  EXPECT_THROW(calibrateAxis(poses, {0, 0, 0}), InvalidInput);
  EXPECT_NO_THROW(calibrateAxis(poses, {0, 0, 100}));
}

}  // namespace
}  // namespace hipnav::geometry
