// Anchored tracking: IR targets and image markers carried into the spatial anchor, with freeze detection.
#include "navigation/anchored_tracking.h"

#include <algorithm>
#include <chrono>
#include <set>

#include "base/error.h"
#include "tracking/fiducial/tag_regions.h"
#include "tracking/fiducial/marker_pose.h"
#include "geometry/pose_covariance.h"
#include "tracking/ir/stereo_tracker.h"
#include "tracking/ir/tof_tracker.h"

namespace hipnav::navigation {
namespace {

using geometry::Rigid3;
namespace fiducial = tracking::fiducial;
namespace ir = tracking::ir;

// A pose covariance from the sensor's axes carried into the anchor frame with the head pose's own error (about the
// sensor: the headset's sensors sit a few centimetres from its origin).
// A thing's pose in the anchor from its pose in the sensor, both errors independent: the sensor's place in the
// anchor (the head pose, and for the pv its extrinsic) and the measurement's.
geometry::PoseCovariance anchorCovariance(const geometry::PoseCovariance& sensor_covariance, const Rigid3& anchor_from_sensor,
                                          const geometry::PoseCovariance& anchor_from_sensor_covariance, const Rigid3& anchor_from_target) {
  return geometry::composeCovariance(anchor_from_sensor, anchor_from_sensor_covariance, anchor_from_sensor.inverse() * anchor_from_target,
                                     sensor_covariance);
}

}  // namespace

TimePoint hostTime(const sensors::FrameHeader& header) {
  return TimePoint(std::chrono::duration_cast<Duration>(std::chrono::nanoseconds(header.host_time_ns)));
}

struct AnchoredTracking::Trackers {
  fiducial::TagRegionDetector detector;
  std::unique_ptr<fiducial::TagRegionDetector> full_resolution;  // when the options decimate: for calibrations
  std::unique_ptr<ir::TofTargetTracker> tof;
  std::unique_ptr<ir::StereoTargetTracker> stereo;
  Trackers(fiducial::AprilTagDetectorOptions options, fiducial::TagRegionOptions regions) : detector(std::move(options), regions) {}
};

void AnchoredTrackingOptions::validate() const {
  const std::set<std::string> reserved{"anchor", "headset", "robot", "drill", "femur"};
  std::set<std::string> names;
  auto add = [&](const std::string& name) {
    if (reserved.count(name)) throw InvalidInput("tracking: '" + name + "' is a reserved frame name, not a marker's");
    if (!names.insert(name).second) throw InvalidInput("tracking: the name '" + name + "' is used twice");
  };
  for (const auto& t : ir_targets) add(t.name);
  for (const auto& m : image_markers) {
    add(m.name);
    if (m.family != image_markers.front().family)
      throw InvalidInput("tracking: image markers of different AprilTag families (" + m.family + ", " +
                         image_markers.front().family + ")");
  }
  if (!(max_marker_reprojection_px > 0))
    throw InvalidInput("tracking: max_marker_reprojection_px must be positive, not " + std::to_string(max_marker_reprojection_px));
  if (!(tag_decimate >= 1)) throw InvalidInput("tracking: tag_decimate must be at least 1, not " + std::to_string(tag_decimate));
  tag_regions.validate();
  if (!(continuity_ms >= 0)) throw InvalidInput("tracking: continuity_ms must be >= 0, not " + std::to_string(continuity_ms));
  if (!(head_pose_sigma_mm >= 0) || !(head_pose_sigma_deg >= 0))
    throw InvalidInput("tracking: head_pose_sigma_mm and head_pose_sigma_deg must be >= 0");
  for (const auto& entry : pose_tracks) {
    const std::string& name = entry.first;  // not a structured binding: clang 14 (the fuzz build) cannot capture it
    if (std::none_of(ir_targets.begin(), ir_targets.end(), [&](const model::IrTargetDefinition& t) { return t.name == name; }))
      throw InvalidInput("tracking: pose_tracks names '" + name + "', which is no IR target tracked here");
    entry.second.validate();
  }
}

AnchoredTracking::AnchoredTracking(RigCalibration rig, AnchoredTrackingOptions options)
    : rig_(std::move(rig)), options_(std::move(options)) {
  options_.validate();
  pv_extrinsic_covariance_ = pvRelativeCovariance();
  fiducial::AprilTagDetectorOptions detector;
  if (!options_.image_markers.empty()) detector.family = options_.image_markers.front().family;
  detector.quad_decimate = options_.tag_decimate;
  trackers_ = std::make_unique<Trackers>(detector, options_.tag_regions);
  if (detector.quad_decimate > 1) {
    detector.quad_decimate = 1;
    trackers_->full_resolution = std::make_unique<fiducial::TagRegionDetector>(detector, options_.tag_regions);
  }
  for (const auto& t : options_.ir_targets) {
    const auto named = options_.pose_tracks.find(t.name);
    ir_tracks_.emplace(t.name, PoseTrack(named != options_.pose_tracks.end() ? named->second : PoseTrackOptions::patient()));
  }
  if (!options_.ir_targets.empty()) {
    if (options_.ir_sensor == IrSensor::tof)
      trackers_->tof = std::make_unique<ir::TofTargetTracker>(options_.ir_targets);
    else
      trackers_->stereo = std::make_unique<ir::StereoTargetTracker>(options_.ir_targets);
  }
}

AnchoredTracking::~AnchoredTracking() = default;

// The pv camera's extrinsic error relative to the IR sensor the targets are measured with: a drill's cube seen by
// the pv and the femur's target by the IR sensor carry it. The IR sensor is the reference: between things it
// measures in one frame its own error cancels. Each calibrated on its own (the factory's), both errors count; the
// pv calibrated against that sensor (calibrate pv), only that calibration's; against another, that one's as well.
geometry::PoseCovariance AnchoredTracking::pvRelativeCovariance() const {
  const geometry::CalibrationSigma pv = rig_.sigmaOrFactory("holo_from_pv");
  geometry::PoseCovariance c = pv.covariance(rig_.holo_from_pv);
  if (options_.ir_targets.empty()) return c;
  const std::string reference = options_.ir_sensor == IrSensor::tof ? "holo_from_tof" : "holo_from_stereo_left";
  auto isotropic = [&](const std::string& field) {
    return rig_.sigmaOrFactory(field).covariance(Rigid3());
  };
  if (pv.relative_to != reference) {
    c += isotropic(reference);
    if (!pv.relative_to.empty()) c += isotropic(pv.relative_to);
  }
  return c;
}

bool AnchoredTracking::usesFrame(const std::string& stream, const sensors::Frame& frame) const {
  if (std::holds_alternative<sensors::ColorFrame>(frame)) return stream == "pv" && !options_.image_markers.empty();
  return (std::holds_alternative<sensors::TofFrame>(frame) && trackers_->tof && stream == "tof") ||
         (std::holds_alternative<sensors::StereoIrFrame>(frame) && trackers_->stereo && stream == "stereo_ir");
}

std::vector<AnchoredTracking::Processed> AnchoredTracking::process(const std::string& stream, const sensors::FramePtr& frame) {
  std::vector<Processed> done;
  if (!frame) return done;
  auto run = [&](const std::string& name, const sensors::Frame& f) {
    track(f);
    done.push_back({name, sensors::headerOf(f)});
  };
  if (const auto* pose = std::get_if<sensors::PoseRecord>(frame.get()); pose && stream == "headset") {
    processHeadset(*pose);
    // Frames that waited for this head pose (or are older than it) can be anchored now.
    for (const auto& [name, waiting] : wait_.release(pose->header.device_time_ns)) run(name, *waiting);
  } else if (const auto* robot = std::get_if<sensors::RobotState>(frame.get())) {
    base_from_ee_ = robot->base_from_ee;
    statuses_["robot"] = {"robot", "ok", "", 0, hostTime(robot->header)};
  } else if (usesFrame(stream, *frame)) {
    for (const auto& [name, ready] : wait_.admit(stream, frame, head_record_ns_)) run(name, *ready);
  }
  return done;
}

void AnchoredTracking::track(const sensors::Frame& frame) {
  try {
    if (const auto* color = std::get_if<sensors::ColorFrame>(&frame))
      processPv(*color);
    else
      processIr(frame);
  } catch (const std::exception& e) {
    // A malformed frame (wrong channel count, impossible intrinsics, non-finite numbers) loses its things' poses.
    const TimePoint stamp = hostTime(sensors::headerOf(frame));
    const bool pv = std::holds_alternative<sensors::ColorFrame>(frame);
    if (pv)
      for (const auto& m : options_.image_markers) setAnchored(m.name, std::nullopt, "bad_frame", e.what(), 0, stamp);
    else
      for (const auto& t : options_.ir_targets) setAnchored(t.name, std::nullopt, "bad_frame", e.what(), 0, stamp);
  }
}

void AnchoredTracking::setAnchored(const std::string& name, const std::optional<Rigid3>& anchor_from_thing,
                                   const std::string& status, const std::string& reason, double quality, TimePoint stamp,
                                   const std::optional<geometry::PoseCovariance>& covariance) {
  statuses_[name] = {name, status, reason, quality, stamp};
  if (anchor_from_thing && status == "ok")
    graph_.setTransform("anchor", name, *anchor_from_thing, stamp, covariance);
  else
    graph_.removeTransform("anchor", name);
}

void AnchoredTracking::processHeadset(const sensors::PoseRecord& pose) {
  SourceStatus& s = statuses_["headset"];
  s = {"headset", "ok", "", 0, hostTime(pose.header)};
  // Good or not, the head's state at this instant is known: a frame of it need not wait for another.
  head_record_ns_ = std::max(head_record_ns_.value_or(pose.header.device_time_ns), pose.header.device_time_ns);
  if (pose.status != "ok") {
    s.status = pose.status;
    head_.clear();  // the head poses around a lost one cannot be interpolated across it
    return;
  }
  if (pose.dst != "anchor" || pose.src != "holo") {
    s.status = "bad_frame";
    s.reason = "a headset pose must be anchor_from_holo, not " + pose.dst + "_from_" + pose.src;
    return;
  }
  // Inside-out tracking jitters: the very same pose again means a stuck tracker, whatever its clock says.
  const bool repeated = last_head_pose_ && *last_head_pose_ == pose.dst_from_src.matrix();
  last_head_pose_ = pose.dst_from_src.matrix();
  if (repeated) {
    s.status = "frozen";
    s.reason = "the headset repeats its last pose";
    head_.clear();
  } else if (!head_.add(pose.header.device_time_ns, pose.dst_from_src)) {
    s.status = "frozen";
    s.reason = "the headset's pose time did not advance";
  }
}

void AnchoredTracking::processPv(const sensors::ColorFrame& frame) {
  const TimePoint stamp = hostTime(frame.header);
  const auto head = head_.at(frame.header.device_time_ns);
  const bool is_frozen = freeze_.frozen("pv", frame.header, sampleBytes(frame.rgb));
  fiducial::TagRegionDetector& detector =
      full_resolution_tags_ && trackers_->full_resolution ? *trackers_->full_resolution : trackers_->detector;
  const auto detections = is_frozen || !head ? std::vector<fiducial::TagDetection>{} : detector.detect(frame.rgb, frame.header.device_time_ns);
  for (const model::MarkerDefinition& marker : options_.image_markers) {
    if (is_frozen) {
      setAnchored(marker.name, std::nullopt, "frozen", "the pv camera repeats its last image", 0, stamp);
      continue;
    }
    if (!head) {
      setAnchored(marker.name, std::nullopt, "no_head_pose", "no headset pose at the pv frame's time", 0, stamp);
      continue;
    }
    const fiducial::MarkerPose pose = fiducial::estimateMarkerPose(detections, marker, frame.intrinsics);
    const Rigid3 anchor_from_pv = *head * rig_.holo_from_pv;
    if (pose.status == fiducial::MarkerStatus::not_seen) {
      setAnchored(marker.name, std::nullopt, "not_seen", pose.reason, 0, stamp);
      continue;
    }
    Rigid3 anchor_from_marker = anchor_from_pv * pose.cam_from_marker;
    geometry::PoseCovariance cam_covariance = pose.covariance;
    double reprojection_px = pose.reprojection_px;
    std::string status = fiducial::markerStatusName(pose.status);
    std::string reason = pose.reason;
    if (pose.status == fiducial::MarkerStatus::ambiguous && pose.alternative) {
      const Rigid3 other = anchor_from_pv * *pose.alternative;
      if (auto chosen = byContinuity(marker.name, anchor_from_marker, other, stamp)) {
        if (chosen->isApprox(other, 0, 0)) {
          reprojection_px = pose.alternative_reprojection_px;
          cam_covariance = pose.alternative_covariance;
        }
        anchor_from_marker = *chosen;
        status = "ok";
        reason.clear();
      }
    }
    if (status == "ok" && reprojection_px > options_.max_marker_reprojection_px) {
      status = "bad_fit";
      reason = "corners reproject to " + std::to_string(reprojection_px) + " px (limit " +
               std::to_string(options_.max_marker_reprojection_px) + ")";
    }
    if (status == "ok") last_good_[marker.name] = {anchor_from_marker, stamp};
    setAnchored(marker.name, anchor_from_marker, status, reason, reprojection_px, stamp,
                anchorCovariance(cam_covariance, anchor_from_pv,
                                 geometry::composeCovariance(*head, headCovariance(), rig_.holo_from_pv, pv_extrinsic_covariance_),
                                 anchor_from_marker));
  }
}

geometry::PoseCovariance AnchoredTracking::headCovariance() const {
  return geometry::isotropicCovariance(options_.head_pose_sigma_deg, options_.head_pose_sigma_mm);
}

std::optional<Rigid3> AnchoredTracking::byContinuity(const std::string& marker, const Rigid3& a, const Rigid3& b,
                                                     TimePoint stamp) const {
  constexpr double kDeg = 3.14159265358979323846 / 180;
  const auto last = last_good_.find(marker);
  if (last == last_good_.end() || stamp - last->second.stamp > fromMilliseconds(options_.continuity_ms)) return std::nullopt;
  const double da = geometry::rotationDistance(a, last->second.anchor_from_marker);
  const double db = geometry::rotationDistance(b, last->second.anchor_from_marker);
  // One solution near the last pose and the other clearly not: a hand cannot turn the marker that far that fast.
  if (std::min(da, db) < 10 * kDeg && std::max(da, db) > std::min(da, db) + 10 * kDeg) return da < db ? a : b;
  return std::nullopt;
}

void AnchoredTracking::processIr(const sensors::Frame& frame) {
  const sensors::FrameHeader& header = sensors::headerOf(frame);
  const TimePoint stamp = hostTime(header);
  const auto* tof = std::get_if<sensors::TofFrame>(&frame);
  const std::string stream = tof ? "tof" : "stereo_ir";
  if (freeze_.frozen(stream, header, tof ? sampleBytes(tof->reflectivity) : sampleBytes(std::get<sensors::StereoIrFrame>(frame).left))) {
    for (const auto& t : options_.ir_targets)
      setAnchored(t.name, std::nullopt, "frozen", "the " + stream + " sensor repeats its last image", 0, stamp);
    return;
  }
  const auto head = head_.at(header.device_time_ns);
  if (!head) {
    for (const auto& t : options_.ir_targets)
      setAnchored(t.name, std::nullopt, "no_head_pose", "no headset pose at the " + stream + " frame's time", 0, stamp);
    return;
  }
  const ir::IrTrackingResult result = tof ? trackers_->tof->track(*tof) : trackers_->stereo->track(std::get<sensors::StereoIrFrame>(frame));
  const Rigid3 anchor_from_sensor = *head * (tof ? rig_.holo_from_tof : rig_.holo_from_stereo_left);
  for (const ir::TargetPose& pose : result.targets) {
    const TrackedIr tracked = trackIr(pose.target, ir::targetStatusName(pose.status), pose.reason, anchor_from_sensor * pose.sensor_from_target,
                                      pose.covariance, anchor_from_sensor, stamp);
    setAnchored(pose.target, tracked.anchor_from_target, tracked.status, tracked.reason, pose.rms_mm, stamp, tracked.covariance);
  }
}

AnchoredTracking::TrackedIr AnchoredTracking::trackIr(const std::string& name, const std::string& status, const std::string& reason,
                                                      const Rigid3& anchor_from_target, const Eigen::Matrix<double, 6, 6>& sensor_covariance,
                                                      const Rigid3& anchor_from_sensor, TimePoint stamp) {
  PoseTrack& track = ir_tracks_.at(name);
  const bool filtering = options_.pose_tracks.count(name) && options_.pose_tracks.at(name).filter;
  // The track weighs each pose by its covariance, so a filtering track also takes the poses too noisy on their own.
  if (!(status == "ok" || (filtering && status == "uncertain"))) return {std::nullopt, status, reason};
  const Eigen::Matrix<double, 6, 6> covariance = anchorCovariance(sensor_covariance, anchor_from_sensor, headCovariance(), anchor_from_target);
  const TrackedPose tracked = track.update(anchor_from_target, covariance, toSeconds(stamp.time_since_epoch()));
  if (tracked.verdict == TrackVerdict::suspect) return {std::nullopt, "suspect", tracked.reason};
  if (!filtering) return {anchor_from_target, status, reason, covariance};
  const double predicted_mm = geometry::predictedErrorMm(tracked.covariance, tracked.pose, Eigen::Vector3d::Zero());
  const double predicted_deg = geometry::predictedRotationDeg(tracked.covariance);
  const ir::TargetFitOptions budget;
  if (predicted_mm > budget.max_predicted_error_mm || predicted_deg > budget.max_predicted_rotation_deg)
    return {std::nullopt, "uncertain", "filtered, still " + std::to_string(predicted_mm) + " mm, " + std::to_string(predicted_deg) + " deg"};
  return {tracked.pose, "ok", "", tracked.covariance};
}

}  // namespace hipnav::navigation
