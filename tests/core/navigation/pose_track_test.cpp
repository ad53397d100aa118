// The pose track: a jump is held as suspect until confirmed, a new track needs confirming, and the filter's
// estimate of a still or steadily moving pose beats the measurements, with a covariance that covers its error.
#include "navigation/pose_track.h"

#include <gtest/gtest.h>

#include <random>

#include "base/error.h"

namespace hipnav::navigation {
namespace {

using geometry::Rigid3;

constexpr double kDeg = 3.14159265358979323846 / 180;
constexpr double kRate = 30;

// Measurement noise per axis, about what a ToF frame gives the femur target at 800 mm: 1 mm and 1 degree.
constexpr double kNoiseMm = 1.0, kNoiseDeg = 1.0;
PoseCovariance6 noiseCovariance() {
  PoseCovariance6 c = PoseCovariance6::Zero();
  c.topLeftCorner<3, 3>() = std::pow(kNoiseDeg * kDeg, 2) * Eigen::Matrix3d::Identity();
  c.bottomRightCorner<3, 3>() = kNoiseMm * kNoiseMm * Eigen::Matrix3d::Identity();
  return c;
}

Rigid3 noisy(const Rigid3& truth, std::mt19937_64& rng) {
  std::normal_distribution<double> n(0, 1);
  const Eigen::Vector3d w(n(rng), n(rng), n(rng)), t(n(rng), n(rng), n(rng));
  // The rotation error turns the target about its own origin (the covariance's convention), not about the sensor.
  return Rigid3(Rigid3::fromAxisAngle(kNoiseDeg * kDeg * w).rotationMatrix() * truth.rotationMatrix(), truth.translation() + kNoiseMm * t);
}

TEST(PoseTrack, ANewTrackIsSuspectUntilTheNextFrameAgrees) {
  PoseTrack track;
  const Rigid3 pose = Rigid3::translation({10, 20, 600});
  EXPECT_EQ(track.update(pose, noiseCovariance(), 0).verdict, TrackVerdict::suspect);
  EXPECT_EQ(track.update(pose, noiseCovariance(), 1 / kRate).verdict, TrackVerdict::ok);
  // A gap longer than max_gap_s: a new track again.
  EXPECT_EQ(track.update(pose, noiseCovariance(), 1.0).verdict, TrackVerdict::suspect);
}

TEST(PoseTrack, AOneFrameJumpIsSuspectAndTheTrackGoesOn) {
  PoseTrack track;
  std::mt19937_64 rng(3);
  const Rigid3 truth = Rigid3::fromAxisAngle({0.1, 0.2, 0.3}, {10, 20, 600});
  for (int i = 0; i < 10; ++i) track.update(noisy(truth, rng), noiseCovariance(), i / kRate);
  // The wrong pose: 18 mm and 10 degrees off, for one frame.
  const Rigid3 wrong(Rigid3::fromAxisAngle({0, 0, 10 * kDeg}).rotationMatrix() * truth.rotationMatrix(), truth.translation() + Eigen::Vector3d(18, 0, 0));
  const TrackedPose jumped = track.update(wrong, noiseCovariance(), 10 / kRate);
  EXPECT_EQ(jumped.verdict, TrackVerdict::suspect);
  EXPECT_NE(jumped.reason.find("jumped"), std::string::npos) << jumped.reason;
  EXPECT_EQ(track.update(noisy(truth, rng), noiseCovariance(), 11 / kRate).verdict, TrackVerdict::ok);
  // 2 mm in one frame (60 mm/s) of a femur is no jump.
  EXPECT_EQ(track.update(Rigid3::translation({2, 0, 0}) * truth, noiseCovariance(), 12 / kRate).verdict, TrackVerdict::ok);
}

TEST(PoseTrack, AThingThatReallyMovedIsConfirmedByTheNextFrame) {
  PoseTrack track;
  std::mt19937_64 rng(4);
  const Rigid3 before = Rigid3::translation({0, 0, 600}), after = Rigid3::translation({40, 0, 600});
  for (int i = 0; i < 10; ++i) track.update(noisy(before, rng), noiseCovariance(), i / kRate);
  EXPECT_EQ(track.update(noisy(after, rng), noiseCovariance(), 10 / kRate).verdict, TrackVerdict::suspect);
  EXPECT_EQ(track.update(noisy(after, rng), noiseCovariance(), 11 / kRate).verdict, TrackVerdict::ok);
  EXPECT_EQ(track.update(noisy(after, rng), noiseCovariance(), 12 / kRate).verdict, TrackVerdict::ok);
}

// Still, then moving at a steady 100 mm/s: the filtered pose is better than each measurement, and its covariance's
// 99 % bound covers its error.
TEST(PoseTrack, TheFilterBeatsTheMeasurementsAndItsCovarianceCoversItsError) {
  PoseTrackOptions options;
  options.filter = true;
  PoseTrack track(options);
  std::mt19937_64 rng(5);
  double measured_ss = 0, filtered_ss = 0;
  int n = 0, covered = 0, ok = 0;
  for (int i = 0; i < 600; ++i) {
    const double t = i / kRate;
    const double x = t < 10 ? 0 : 100 * (t - 10);
    const Rigid3 truth = Rigid3::fromAxisAngle({0.1, 0.2, 0.3}, {x, 20, 600});
    const Rigid3 measured = noisy(truth, rng);
    const TrackedPose out = track.update(measured, noiseCovariance(), t);
    ok += out.verdict == TrackVerdict::ok;
    if (i < 30) continue;  // converging
    const double error = (out.pose.translation() - truth.translation()).norm();
    measured_ss += (measured.translation() - truth.translation()).squaredNorm();
    filtered_ss += error * error;
    covered += error <= 2.576 * std::sqrt(out.covariance.bottomRightCorner<3, 3>().trace());
    ++n;
  }
  EXPECT_GE(ok, 597);  // the first frame, and the start of the motion held for at most two
  std::printf("measured %.3f mm RMS, filtered %.3f mm RMS, covered %d of %d\n", std::sqrt(measured_ss / n), std::sqrt(filtered_ss / n), covered, n);
  EXPECT_LT(std::sqrt(filtered_ss / n), 0.6 * std::sqrt(measured_ss / n));
  EXPECT_GE(covered, 0.99 * n);
}

TEST(PoseTrack, RefusesBadOptions) {
  PoseTrackOptions o;
  o.confirm_frames = 0;
  EXPECT_THROW(PoseTrack{o}, InvalidInput);
  o = {};
  o.velocity_change_mm_s = 0;
  EXPECT_THROW(PoseTrack{o}, InvalidInput);
}

}  // namespace
}  // namespace hipnav::navigation
