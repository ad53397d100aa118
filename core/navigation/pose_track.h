// Temporal consistency of one tracked thing's poses: a constant-velocity Kalman filter on the pose (error state:
// rotation, position, angular velocity, velocity), whose innovation test holds a pose that jumps beyond what the
// thing can do as `suspect` until the next frames confirm it, and which can report the filtered pose. The pose keeps
// its frame's stamp, so filtering adds nothing to the staleness check.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>

#include "geometry/pose_covariance.h"
#include "geometry/rigid3.h"

namespace hipnav::navigation {

// Covariance of a pose (geometry/pose_covariance.h): (dw, dv), the small rotation and the origin's displacement,
// both in the frame the pose maps into.
using PoseCovariance6 = geometry::PoseCovariance;

struct PoseTrackOptions {
  // What the thing can do: how much its velocity may change over one second (1 sigma of the constant-velocity
  // model's random walk, white acceleration). The defaults fit a femur on the table pushed by the surgeon; a
  // hand-held drill needs about ten times more.
  double velocity_change_mm_s = 20;
  double turn_rate_change_deg_s = 5;
  double gate_chi2 = 22.46;   // chi-square(6) at 99.9 %: an innovation beyond it is a jump
  int confirm_frames = 2;     // consecutive mutually consistent poses that start (or restart) a track
  double max_gap_s = 0.3;     // frames further apart start a new track
  bool filter = false;        // report the filtered pose and covariance (else the measured ones, only gated)
  // The limits of the two standard roles.
  static PoseTrackOptions patient();
  static PoseTrackOptions handHeld();
  void validate() const;  // throws InvalidInput
};

enum class TrackVerdict { ok, suspect };

struct TrackedPose {
  TrackVerdict verdict = TrackVerdict::suspect;
  geometry::Rigid3 pose;                               // filtered (options.filter) or as measured
  PoseCovariance6 covariance = PoseCovariance6::Zero();  // of `pose`
  double innovation_chi2 = 0;                          // of this measurement against the track's prediction
  std::string reason;                                  // why suspect
};

class PoseTrack {
 public:
  explicit PoseTrack(PoseTrackOptions options = {});
  // One measured pose at `t_s` (seconds, increasing) with its covariance.
  TrackedPose update(const geometry::Rigid3& measured, const PoseCovariance6& covariance, double t_s);
  // The thing was not seen: nothing changes until the next pose, which a gap beyond max_gap_s makes a new track.
  void reset();
  bool confirmed() const { return main_.has_value() && main_->confirmations >= options_.confirm_frames; }

 private:
  struct Filter {
    geometry::Rigid3 pose;
    Eigen::Vector3d velocity = Eigen::Vector3d::Zero(), angular_velocity = Eigen::Vector3d::Zero();
    Eigen::Matrix<double, 12, 12> covariance;  // (dw, dp, dw_rate, dv)
    double t_s = 0;
    int confirmations = 0;
  };
  Filter start(const geometry::Rigid3& measured, const PoseCovariance6& covariance, double t_s) const;
  void predict(Filter& f, double t_s) const;
  // The innovation's chi-square, and the update when `apply`.
  double innovate(Filter& f, const geometry::Rigid3& measured, const PoseCovariance6& covariance, bool apply) const;
  TrackedPose output(const Filter& f, const geometry::Rigid3& measured, const PoseCovariance6& covariance, double chi2) const;

  PoseTrackOptions options_;
  std::optional<Filter> main_;
  std::optional<Filter> candidate_;  // a new track that the measurements follow while the main one rejects them
};

}  // namespace hipnav::navigation
