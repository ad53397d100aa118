// The pv camera against the IR sensor: marker poses in the pv frames paired with the target's IR pose at their instants.
#include "navigation/pv_calibration.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "base/error.h"
#include "tracking/fiducial/apriltag_detector.h"
#include "tracking/fiducial/marker_pose.h"
#include "tracking/ir/stereo_tracker.h"
#include "tracking/ir/tof_tracker.h"

namespace hipnav::navigation {

namespace fiducial = tracking::fiducial;
using geometry::Rigid3;

namespace {
constexpr double kDeg = 180 / M_PI;
}  // namespace

void PvCalibrationOptions::validate() const {
  if (!(max_gap_s > 0 && max_step_mm > 0 && max_step_deg > 0)) throw InvalidInput("pv calibration: the pairing limits must be positive");
  if (!(min_pair_spacing_s >= 0)) throw InvalidInput("pv calibration: min_pair_spacing_s must not be negative");
  if (!(max_reprojection_px > 0 && max_target_error_mm > 0)) throw InvalidInput("pv calibration: the quality limits must be positive");
  if (!(tag_decimate >= 1)) throw InvalidInput("pv calibration: tag_decimate must be >= 1");
  if (!(axis_min_rotation_deg > 0)) throw InvalidInput("pv calibration: axis_min_rotation_deg must be positive");
}

struct PvCalibrationCollector::Trackers {
  fiducial::AprilTagDetector tags;
  std::unique_ptr<tracking::ir::TofTargetTracker> tof;
  std::unique_ptr<tracking::ir::StereoTargetTracker> stereo;
  Trackers(fiducial::AprilTagDetectorOptions detector, const model::IrTargetDefinition& target, IrSensor sensor) : tags(std::move(detector)) {
    if (sensor == IrSensor::tof) tof = std::make_unique<tracking::ir::TofTargetTracker>(std::vector{target});
    else stereo = std::make_unique<tracking::ir::StereoTargetTracker>(std::vector{target});
  }
};

PvCalibrationCollector::PvCalibrationCollector(model::MarkerDefinition marker, model::IrTargetDefinition target, PvCalibrationOptions options)
    : marker_(std::move(marker)), target_(std::move(target)), options_(options) {
  options_.validate();
  if (marker_.tags.empty()) throw InvalidInput("pv calibration: the marker '" + marker_.name + "' has no tags");
  fiducial::AprilTagDetectorOptions detector;
  detector.family = marker_.family;
  detector.quad_decimate = options_.tag_decimate;
  trackers_ = std::make_unique<Trackers>(detector, target_, options_.sensor);
}

PvCalibrationCollector::~PvCalibrationCollector() = default;

const char* PvCalibrationCollector::sensorField() const {
  return options_.sensor == IrSensor::tof ? "holo_from_tof" : "holo_from_stereo_left";
}

void PvCalibrationCollector::addTof(const sensors::TofFrame& frame) {
  if (!trackers_->tof) throw InvalidInput("pv calibration: a ToF frame, but the target is tracked in the stereo pair");
  addTarget(frame.header.device_time_ns, trackers_->tof->track(frame));
}

void PvCalibrationCollector::addStereo(const sensors::StereoIrFrame& frame) {
  if (!trackers_->stereo) throw InvalidInput("pv calibration: a stereo frame, but the target is tracked in the ToF");
  addTarget(frame.header.device_time_ns, trackers_->stereo->track(frame));
}

void PvCalibrationCollector::addTarget(std::int64_t device_time_ns, const tracking::ir::IrTrackingResult& result) {
  ++ir_frames_;
  const tracking::ir::TargetPose& pose = result.targets.front();
  // Only confident poses: an interpolated pair inherits the worse of its two frames.
  if (pose.status != tracking::ir::TargetStatus::ok || pose.predicted_error_mm > options_.max_target_error_mm) return;
  targets_.push_back({device_time_ns, pose.sensor_from_target});
}

void PvCalibrationCollector::addPv(const sensors::ColorFrame& frame) {
  ++pv_frames_;
  const fiducial::MarkerPose pose = fiducial::estimateMarkerPose(trackers_->tags.detect(frame.rgb), marker_, frame.intrinsics);
  if (pose.status != fiducial::MarkerStatus::ok || pose.reprojection_px > options_.max_reprojection_px) return;
  markers_.push_back({frame.header.device_time_ns, pose.cam_from_marker});
}

std::vector<PvCalibrationPair> PvCalibrationCollector::pairs() const {
  auto byTime = [](const Sample& a, const Sample& b) { return a.device_time_ns < b.device_time_ns; };
  std::vector<Sample> targets = targets_, markers = markers_;
  std::sort(targets.begin(), targets.end(), byTime);
  std::sort(markers.begin(), markers.end(), byTime);
  const auto max_gap_ns = static_cast<std::int64_t>(options_.max_gap_s * 1e9);
  const auto spacing_ns = static_cast<std::int64_t>(options_.min_pair_spacing_s * 1e9);
  std::vector<PvCalibrationPair> out;
  std::int64_t last_ns = INT64_MIN;
  for (const Sample& m : markers) {
    if (last_ns != INT64_MIN && m.device_time_ns - last_ns < spacing_ns) continue;
    // The IR frames on both sides of the pv frame, close in time and with little motion between them.
    const auto after = std::lower_bound(targets.begin(), targets.end(), m, byTime);
    if (after == targets.begin() || after == targets.end()) continue;
    const Sample& before = *std::prev(after);
    if (after->device_time_ns - before.device_time_ns > max_gap_ns) continue;
    if (geometry::translationDistance(before.pose, after->pose) > options_.max_step_mm ||
        geometry::rotationDistance(before.pose, after->pose) * kDeg > options_.max_step_deg)
      continue;
    const double span = static_cast<double>(after->device_time_ns - before.device_time_ns);
    const double w = span > 0 ? static_cast<double>(m.device_time_ns - before.device_time_ns) / span : 0.0;
    out.push_back({static_cast<double>(m.device_time_ns) * 1e-9, geometry::interpolate(before.pose, after->pose, w), m.pose});
    last_ns = m.device_time_ns;
  }
  return out;
}

PvCalibrationResult PvCalibrationCollector::calibrate(const Rigid3& holo_from_ir, const robot::HandEyeOptions& options) const {
  PvCalibrationResult r;
  r.pv_frames = pv_frames_;
  r.ir_frames = ir_frames_;
  r.markers_seen = static_cast<int>(markers_.size());
  r.targets_seen = static_cast<int>(targets_.size());
  if (r.markers_seen == 0)
    throw InvalidInput("pv calibration: the marker '" + marker_.name + "' was not seen (well fitted) in any of " +
                       std::to_string(pv_frames_) + " pv frames");
  if (r.targets_seen == 0)
    throw InvalidInput("pv calibration: the IR target '" + target_.name + "' was not tracked (ok, within " +
                       std::to_string(options_.max_target_error_mm) + " mm) in any of " + std::to_string(ir_frames_) + " IR sensor frames");
  r.pairs = pairs();
  // The hand-eye form: base_from_ee = target_from_ir, cam_from_marker = pv_from_marker, ee_from_cam = ir_from_pv.
  std::vector<robot::HandEyePair> hand_eye;
  for (const PvCalibrationPair& p : r.pairs) hand_eye.push_back({p.ir_from_target.inverse(), p.pv_from_marker});
  robot::HandEyeOptions hand_eye_options = options;
  hand_eye_options.axis_min_rotation_rad = std::max(options.axis_min_rotation_rad, options_.axis_min_rotation_deg / kDeg);
  try {
    r.fit = robot::calibrateHandEye(hand_eye, hand_eye_options);
  } catch (const InvalidInput& e) {
    throw InvalidInput("pv calibration: " + std::to_string(r.pairs.size()) + " pairs (the marker in " + std::to_string(r.markers_seen) +
                       " pv frames, the target in " + std::to_string(r.targets_seen) + " IR sensor frames) cannot calibrate: " + e.what());
  }
  r.ir_from_pv = r.fit.ee_from_cam;
  r.holo_from_pv = holo_from_ir * r.ir_from_pv;
  r.target_from_marker = r.fit.base_from_marker;
  const double n = static_cast<double>(r.pairs.size());
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const PvCalibrationPair& p : r.pairs) centre += p.pv_from_marker.translation() / n;
  r.mean_distance_mm = centre.norm();
  r.predicted = {std::max(0.2, 2 * r.fit.rms_mm / std::sqrt(n)), std::max(0.05, 2 * r.fit.rms_rad * kDeg / std::sqrt(n)), centre, sensorField()};
  return r;
}

}  // namespace hipnav::navigation
