// Pivot calibration on synthetic pivots with known answers and on a real optical-tracker recording.
#include "geometry/pivot_calibration.h"

#include <gtest/gtest.h>

#include <fstream>
#include <random>
#include <sstream>

#include "base/error.h"
#include "support/temp_dir.h"

namespace hipnav::geometry {
namespace {

std::vector<Rigid3> pivots(const Eigen::Vector3d& tip, const Eigen::Vector3d& pivot, double max_angle_rad, double noise_mm,
                           int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> angle(-max_angle_rad, max_angle_rad);
  std::normal_distribution<double> noise(0, noise_mm);
  std::vector<Rigid3> poses;
  for (int i = 0; i < n; ++i) {
    const Eigen::Matrix3d r = (Eigen::AngleAxisd(angle(rng), Eigen::Vector3d::UnitX()) *
                               Eigen::AngleAxisd(angle(rng), Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(3 * angle(rng), Eigen::Vector3d::UnitZ()))
                                  .toRotationMatrix();
    // The marker turns about the tip, which stays on the pivot: t = pivot - R tip.
    const Eigen::Vector3d t = pivot - r * tip + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    poses.emplace_back(r, t);
  }
  return poses;
}

TEST(PivotCalibration, RecoversTheTipAndThePivot) {
  const Eigen::Vector3d tip(12, -4, 160), pivot(-420, -30, -2000);
  const PivotCalibrationResult exact = calibratePivot(pivots(tip, pivot, 0.5, 0, 50, 1));
  EXPECT_LT((exact.tip_in_marker_mm - tip).norm(), 1e-9);
  EXPECT_LT((exact.pivot_in_tracker_mm - pivot).norm(), 1e-9);
  EXPECT_LT(exact.rms_mm, 1e-9);
  const PivotCalibrationResult noisy = calibratePivot(pivots(tip, pivot, 0.5, 0.25, 400, 2));
  EXPECT_LT((noisy.tip_in_marker_mm - tip).norm(), 0.2);
  EXPECT_LT((noisy.pivot_in_tracker_mm - pivot).norm(), 0.2);
  EXPECT_NEAR(noisy.rms_mm, 0.25 * std::sqrt(3.0), 0.1);  // the residual is the 3-D noise
  EXPECT_EQ(noisy.poses, 400);
}

TEST(PivotCalibration, RefusesDegenerateMotion) {
  const Eigen::Vector3d tip(0, 0, 150), pivot(0, 0, -1500);
  const auto one = pivots(tip, pivot, 0.5, 0, 1, 3);
  EXPECT_THROW(calibratePivot(std::vector<Rigid3>(20, one.front())), InvalidInput);  // one pose, repeated
  EXPECT_THROW(calibratePivot(pivots(tip, pivot, 0.5, 0, 5, 3)), InvalidInput);     // too few poses
  try {
    calibratePivot(pivots(tip, pivot, 0.02, 0, 50, 4));  // barely turned
    FAIL();
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("turned only"), std::string::npos) << e.what();
  }
}

// A spin about the tool's own axis turns the marker far, but about one line: the tip could slide along it unseen.
TEST(PivotCalibration, RefusesATurnAboutOneLineOnly) {
  const Eigen::Vector3d tip(0, 0, 150), pivot(10, 20, -1500);
  std::vector<Rigid3> spin;
  for (int i = 0; i < 60; ++i) {
    const Eigen::Matrix3d r = Eigen::AngleAxisd(0.02 * i, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    spin.emplace_back(r, pivot - r * tip);
  }
  try {
    calibratePivot(spin);
    FAIL() << "a spin about one axis calibrated a pivot";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("one line only"), std::string::npos) << e.what();
  }
  // The same spin with a cone of 10 degrees about the tip is a pivot.
  for (int i = 0; i < 60; ++i) {
    const Eigen::Matrix3d r = (Eigen::AngleAxisd(0.17, Eigen::Vector3d(std::cos(0.1 * i), std::sin(0.1 * i), 0)) *
                               Eigen::AngleAxisd(0.02 * i, Eigen::Vector3d::UnitZ())).toRotationMatrix();
    spin.emplace_back(r, pivot - r * tip);
  }
  const PivotCalibrationResult r = calibratePivot(spin);
  EXPECT_LT((r.tip_in_marker_mm - tip).norm(), 1e-6);
  EXPECT_GT(r.second_axis_spread_deg, 4);
}

// The real recording (scikit-surgerycore's pivot data: an NDI-type tracker about 2 m away, 1,151 poses). No
// reference is shipped with it: check that the fit explains the data to the tracker's noise at that range and is
// stable across halves of it. (Measured: tip [-14.476, 395.143, -7.558] mm, RMS 3.18 mm as a 3-D distance.)
TEST(PivotCalibration, ARealTrackerRecording) {
  std::ifstream in(hipnav::testing::testData() / "tracking/pivot_calibration_matrices.csv");
  ASSERT_TRUE(in);
  std::string line;
  std::getline(in, line);  // header
  std::vector<Rigid3> poses;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string cell;
    std::getline(ss, cell, ',');  // timestamp
    std::array<double, 16> m{};
    for (double& v : m) {
      std::getline(ss, cell, ',');
      v = std::stod(cell);
    }
    poses.push_back(Rigid3::fromRowMajor(m, 1e-4));
  }
  ASSERT_EQ(poses.size(), 1151u);
  const PivotCalibrationResult all = calibratePivot(poses);
  EXPECT_LT(all.rms_mm, 3.5);
  EXPECT_NEAR(all.tip_in_marker_mm.norm(), 395.5, 1.0);
  EXPECT_GT(all.rotation_spread_deg, 15);
  const std::vector<Rigid3> even_half(poses.begin(), poses.begin() + 575), odd_half(poses.begin() + 575, poses.end());
  const PivotCalibrationResult a = calibratePivot(even_half), b = calibratePivot(odd_half);
  EXPECT_LT((a.tip_in_marker_mm - b.tip_in_marker_mm).norm(), 5.0);
  RecordProperty("tip_length_mm", std::to_string(all.tip_in_marker_mm.norm()));
  RecordProperty("rms_mm", std::to_string(all.rms_mm));
}

}  // namespace
}  // namespace hipnav::geometry
