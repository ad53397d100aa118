// The constant-velocity pose filter: left-multiplied rotation errors (R_true = Exp(dw) R), first-order transition,
// white-acceleration process noise, Joseph-form updates.
#include "navigation/pose_track.h"

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>

#include "base/error.h"

namespace hipnav::navigation {
namespace {

using geometry::Rigid3;
using Matrix12 = Eigen::Matrix<double, 12, 12>;
using Vector6 = Eigen::Matrix<double, 6, 1>;
constexpr double kDeg = 3.14159265358979323846 / 180;
constexpr double kInitialSpeedSigmaMmS = 300;      // a new track's velocity is unknown: about this fast
constexpr double kInitialTurnSigmaRadS = 90 * kDeg;

// The rotation Exp(w) applied on the left of a pose's rotation, its origin kept.
Rigid3 turned(const Eigen::Vector3d& w, const Rigid3& pose, const Eigen::Vector3d& translation) {
  return Rigid3(Rigid3::fromAxisAngle(w).rotation() * pose.rotation(), translation);
}

std::string number(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.1f", value);
  return text;
}

}  // namespace

PoseTrackOptions PoseTrackOptions::patient() { return {}; }

PoseTrackOptions PoseTrackOptions::handHeld() {
  PoseTrackOptions o;
  o.velocity_change_mm_s = 500;
  o.turn_rate_change_deg_s = 200;
  return o;
}

void PoseTrackOptions::validate() const {
  if (!(velocity_change_mm_s > 0) || !(turn_rate_change_deg_s > 0))
    throw InvalidInput("pose track: velocity_change_mm_s and turn_rate_change_deg_s must be positive");
  if (!(gate_chi2 > 0)) throw InvalidInput("pose track: gate_chi2 must be positive");
  if (confirm_frames < 1 || confirm_frames > 30) throw InvalidInput("pose track: confirm_frames must be in [1, 30]");
  if (!(max_gap_s > 0)) throw InvalidInput("pose track: max_gap_s must be positive");
}

PoseTrack::PoseTrack(PoseTrackOptions options) : options_(options) { options_.validate(); }

void PoseTrack::reset() {
  main_.reset();
  candidate_.reset();
}

PoseTrack::Filter PoseTrack::start(const Rigid3& measured, const PoseCovariance6& covariance, double t_s) const {
  Filter f;
  f.pose = measured;
  f.t_s = t_s;
  f.confirmations = 1;
  f.covariance.setZero();
  f.covariance.topLeftCorner<6, 6>() = covariance;
  f.covariance.block<3, 3>(6, 6) = kInitialTurnSigmaRadS * kInitialTurnSigmaRadS * Eigen::Matrix3d::Identity();
  f.covariance.block<3, 3>(9, 9) = kInitialSpeedSigmaMmS * kInitialSpeedSigmaMmS * Eigen::Matrix3d::Identity();
  return f;
}

void PoseTrack::predict(Filter& f, double t_s) const {
  const double dt = t_s - f.t_s;
  if (!(dt > 0)) return;
  f.pose = turned(f.angular_velocity * dt, f.pose, f.pose.translation() + f.velocity * dt);
  Matrix12 transition = Matrix12::Identity();
  transition.block<3, 3>(0, 6) = dt * Eigen::Matrix3d::Identity();
  transition.block<3, 3>(3, 9) = dt * Eigen::Matrix3d::Identity();
  Matrix12 process = Matrix12::Zero();
  const double turn = options_.turn_rate_change_deg_s * kDeg, push = options_.velocity_change_mm_s;
  for (const auto& [value, at, rate_at] : {std::tuple{turn * turn, 0, 6}, std::tuple{push * push, 3, 9}}) {
    const Eigen::Matrix3d i = Eigen::Matrix3d::Identity();
    process.block<3, 3>(at, at) = value * dt * dt * dt / 3 * i;
    process.block<3, 3>(at, rate_at) = process.block<3, 3>(rate_at, at) = value * dt * dt / 2 * i;
    process.block<3, 3>(rate_at, rate_at) = value * dt * i;
  }
  f.covariance = transition * f.covariance * transition.transpose() + process;
  f.t_s = t_s;
}

double PoseTrack::innovate(Filter& f, const Rigid3& measured, const PoseCovariance6& covariance, bool apply) const {
  Vector6 innovation;
  innovation << Rigid3(measured.rotation() * f.pose.rotation().inverse(), Eigen::Vector3d::Zero()).rotationVector(),
      measured.translation() - f.pose.translation();
  const PoseCovariance6 s = f.covariance.topLeftCorner<6, 6>() + covariance + 1e-9 * PoseCovariance6::Identity();
  const Eigen::LDLT<PoseCovariance6> solver(s);
  const double chi2 = innovation.dot(solver.solve(innovation));
  if (!apply) return chi2;
  const Eigen::Matrix<double, 12, 6> gain = f.covariance.leftCols<6>() * solver.solve(PoseCovariance6::Identity());
  const Eigen::Matrix<double, 12, 1> correction = gain * innovation;
  f.pose = turned(correction.segment<3>(0), f.pose, f.pose.translation() + correction.segment<3>(3));
  f.angular_velocity += correction.segment<3>(6);
  f.velocity += correction.segment<3>(9);
  Eigen::Matrix<double, 6, 12> observe = Eigen::Matrix<double, 6, 12>::Zero();
  observe.leftCols<6>().setIdentity();
  const Matrix12 keep = Matrix12::Identity() - gain * observe;
  f.covariance = keep * f.covariance * keep.transpose() + gain * covariance * gain.transpose();
  f.covariance = 0.5 * (f.covariance + f.covariance.transpose());
  return chi2;
}

TrackedPose PoseTrack::output(const Filter& f, const Rigid3& measured, const PoseCovariance6& covariance, double chi2) const {
  TrackedPose out;
  out.innovation_chi2 = chi2;
  out.pose = options_.filter ? f.pose : measured;
  out.covariance = options_.filter ? PoseCovariance6(f.covariance.topLeftCorner<6, 6>()) : covariance;
  out.verdict = f.confirmations >= options_.confirm_frames ? TrackVerdict::ok : TrackVerdict::suspect;
  if (out.verdict == TrackVerdict::suspect)
    out.reason = "a new track, " + std::to_string(f.confirmations) + " of " + std::to_string(options_.confirm_frames) + " frames";
  return out;
}

TrackedPose PoseTrack::update(const Rigid3& measured, const PoseCovariance6& covariance, double t_s) {
  if (!main_ || !(t_s >= main_->t_s) || t_s - main_->t_s > options_.max_gap_s) {
    main_ = start(measured, covariance, t_s);
    candidate_.reset();
    return output(*main_, measured, covariance, 0);
  }
  predict(*main_, t_s);
  const double chi2 = innovate(*main_, measured, covariance, false);
  if (chi2 <= options_.gate_chi2) {
    innovate(*main_, measured, covariance, true);
    ++main_->confirmations;
    candidate_.reset();
    return output(*main_, measured, covariance, chi2);
  }
  // A jump: the track holds its prediction; the measurement starts or follows a new track, which takes over once
  // confirm_frames poses in a row agree with it (the thing really moved, or the old track was wrong).
  if (candidate_ && t_s - candidate_->t_s <= options_.max_gap_s) {
    predict(*candidate_, t_s);
    if (innovate(*candidate_, measured, covariance, false) <= options_.gate_chi2) {
      innovate(*candidate_, measured, covariance, true);
      if (++candidate_->confirmations >= options_.confirm_frames) {
        main_ = candidate_;
        candidate_.reset();
        return output(*main_, measured, covariance, chi2);
      }
      TrackedPose held = output(*candidate_, measured, covariance, chi2);
      held.reason = "jumped (innovation chi2 " + number(chi2) + "), " + std::to_string(candidate_->confirmations) + " of " +
                    std::to_string(options_.confirm_frames) + " frames confirm the new place";
      return held;
    }
  }
  candidate_ = start(measured, covariance, t_s);
  TrackedPose held = output(*candidate_, measured, covariance, chi2);
  held.verdict = TrackVerdict::suspect;
  held.reason = "jumped: innovation chi2 " + number(chi2) + " beyond " + number(options_.gate_chi2) + " (faster than it can move)";
  return held;
}

}  // namespace hipnav::navigation
