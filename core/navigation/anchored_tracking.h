// The trackers of a navigation session, with every pose carried into the headset's spatial anchor: IR targets
// (ToF or stereo IR) and image markers (the headset's pv camera), each with the head pose of its own instant.
// The result is a frame graph of anchor <- thing edges, stamped with the frames' host times, and a status per
// thing. A lost, frozen or badly fitting thing has no edge: nothing downstream can use it.
//
// Streams: "headset" (PoseRecord anchor_from_holo), "pv" (ColorFrame), "tof" (TofFrame), "stereo_ir"
// (StereoIrFrame), "robot" (RobotState); others are ignored.
#pragma once

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "base/time.h"
#include "geometry/frame_graph.h"
#include "model/ir_target.h"
#include "model/marker.h"
#include "navigation/calibration.h"
#include "navigation/freeze_detector.h"
#include "navigation/head_pose.h"
#include "navigation/pose_track.h"
#include "navigation/pose_wait.h"
#include "sensors/frames.h"
#include "tracking/fiducial/tag_regions.h"

namespace hipnav::navigation {

enum class IrSensor { tof, stereo };  // which headset sensor sees the IR targets

struct AnchoredTrackingOptions {
  IrSensor ir_sensor = IrSensor::tof;
  std::vector<model::IrTargetDefinition> ir_targets;   // tracked in the IR sensor's frames
  std::vector<model::MarkerDefinition> image_markers;  // tracked in the pv frames (one AprilTag family)
  double max_marker_reprojection_px = 1.0;             // an image marker whose corners fit worse is bad_fit
  double tag_decimate = 2.0;                           // AprilTag quad decimation in the pv frames
  tracking::fiducial::TagRegionOptions tag_regions;            // search around the last frame's tags (interval 0: whole frames)
  // A single tag's two-fold ambiguity is resolved by the solution that continues a pose this recent.
  double continuity_ms = 150;
  // Each IR target's poses go through a pose track in the anchor frame (a jump is `suspect` until confirmed; with
  // filter on, the filtered pose and covariance): the limits per target name, PoseTrackOptions::patient() for any
  // not named. Image markers are not tracked so yet (their poses carry no covariance).
  std::map<std::string, PoseTrackOptions> pose_tracks;
  // The head pose's error at one instant (1 sigma), added to each IR and marker pose's covariance in the anchor
  // frame (its rotation moves a target by that angle times its distance): the jitter from frame to frame, taken as
  // independent between frames (conservative for two things seen in one frame, where it cancels). The head
  // tracker's slow drift moves every pose in the anchor alike and cancels in femur_from_drill. An estimate: the
  // simulator's headset jitters 0.1 mm / 0.02 deg.
  double head_pose_sigma_mm = 0.1;
  double head_pose_sigma_deg = 0.02;
  void validate() const;                               // throws InvalidInput
};

// One tracked thing as the monitoring view shows it.
struct SourceStatus {
  std::string name;    // the target's or marker's name, "headset", "robot"
  std::string status;  // ok, lost, not_seen, bad_fit, ambiguous, frozen, no_head_pose, ...
  std::string reason;
  double quality = 0;  // RMS fit (mm) for IR targets, reprojection (px) for image markers
  std::optional<TimePoint> stamp;
};

TimePoint hostTime(const sensors::FrameHeader& header);

class AnchoredTracking {
 public:
  AnchoredTracking(RigCalibration rig, AnchoredTrackingOptions options);
  ~AnchoredTracking();
  AnchoredTracking(const AnchoredTracking&) = delete;
  AnchoredTracking& operator=(const AnchoredTracking&) = delete;

  // A pv or IR frame that went through its tracker.
  struct Processed {
    std::string stream;
    sensors::FrameHeader header;
  };
  // One frame, in arrival order. A pv or IR frame newer than the last head pose waits for the head pose after it
  // (at most one per stream: a newer frame replaces a waiting one, which is then tracked with the poses there
  // are). Returns the tracker frames processed now. Bad frames set statuses, never throw.
  std::vector<Processed> process(const std::string& stream, const sensors::FramePtr& frame);

  geometry::FrameGraph& graph() { return graph_; }
  const geometry::FrameGraph& graph() const { return graph_; }
  const std::map<std::string, SourceStatus>& statuses() const { return statuses_; }
  const std::optional<geometry::Rigid3>& baseFromEe() const { return base_from_ee_; }
  const RigCalibration& rig() const { return rig_; }
  // The pv's tags found at full resolution (quad decimation 1) from the next frame on, whatever tag_decimate says:
  // a calibration wants the best corners (at decimation 2 the drill's cube tilts by up to a degree), guidance the
  // frame rate.
  void setFullResolutionTags(bool on) { full_resolution_tags_ = on; }

 private:
  struct Trackers;
  bool usesFrame(const std::string& stream, const sensors::Frame& frame) const;
  void track(const sensors::Frame& frame);  // a pv or IR frame
  void processPv(const sensors::ColorFrame& frame);
  void processIr(const sensors::Frame& frame);
  void processHeadset(const sensors::PoseRecord& pose);
  // An IR target's pose through its pose track: the anchored pose to publish (or none) and the status.
  struct TrackedIr {
    std::optional<geometry::Rigid3> anchor_from_target;
    std::string status, reason;
    geometry::PoseCovariance covariance = geometry::PoseCovariance::Zero();  // of anchor_from_target
  };
  TrackedIr trackIr(const std::string& name, const std::string& status, const std::string& reason, const geometry::Rigid3& anchor_from_target,
                    const Eigen::Matrix<double, 6, 6>& sensor_covariance, const geometry::Rigid3& anchor_from_sensor, TimePoint stamp);
  // Sets (ok) or removes (anything else) the edge anchor <- `name`, with its covariance, and records the status.
  void setAnchored(const std::string& name, const std::optional<geometry::Rigid3>& anchor_from_thing,
                   const std::string& status, const std::string& reason, double quality, TimePoint stamp,
                   const std::optional<geometry::PoseCovariance>& covariance = std::nullopt);
  // Of a single tag's two solutions, the one that continues the marker's last good pose, if one clearly does.
  std::optional<geometry::Rigid3> byContinuity(const std::string& marker, const geometry::Rigid3& a,
                                               const geometry::Rigid3& b, TimePoint stamp) const;

  geometry::PoseCovariance headCovariance() const;  // the head pose's jitter, options_.head_pose_sigma_*
  geometry::PoseCovariance pvRelativeCovariance() const;  // the pv's extrinsic error against the IR sensor in use

  RigCalibration rig_;
  AnchoredTrackingOptions options_;
  geometry::PoseCovariance pv_extrinsic_covariance_ = geometry::PoseCovariance::Zero();  // of holo_from_pv, see the constructor
  std::unique_ptr<Trackers> trackers_;
  bool full_resolution_tags_ = false;
  geometry::FrameGraph graph_;
  HeadPoseHistory head_;
  std::optional<Eigen::Matrix4d> last_head_pose_;  // the last one received, to spot a stuck head tracker
  std::optional<std::int64_t> head_record_ns_;     // the newest head pose record's time, located or not
  std::map<std::string, SourceStatus> statuses_;
  FreezeDetector freeze_;
  std::optional<geometry::Rigid3> base_from_ee_;
  PoseWait wait_;  // per stream: a frame newer than the last head pose
  struct GoodPose {
    geometry::Rigid3 anchor_from_marker;
    TimePoint stamp;
  };
  std::map<std::string, GoodPose> last_good_;  // per image marker
  std::map<std::string, PoseTrack> ir_tracks_;  // per IR target
};

}  // namespace hipnav::navigation
