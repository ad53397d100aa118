// Hand-eye views: still flange poses found in the robot stream, the board's pose in the colour frames taken there.
#include "navigation/hand_eye_views.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <optional>

#include "base/error.h"
#include "tracking/fiducial/apriltag_detector.h"
#include "tracking/fiducial/marker_pose.h"

namespace hipnav::navigation {

namespace fiducial = tracking::fiducial;
using geometry::Rigid3;

namespace {
constexpr double kDeg = 180 / M_PI;
}  // namespace

void HandEyeViewOptions::validate() const {
  if (!(still_window_s > 0 && still_mm > 0 && still_deg > 0)) throw InvalidInput("hand-eye views: the stillness limits must be positive");
  if (min_frames_per_view < 1) throw InvalidInput("hand-eye views: min_frames_per_view must be at least 1");
  if (!(max_reprojection_px > 0)) throw InvalidInput("hand-eye views: max_reprojection_px must be positive");
  if (!(tag_decimate >= 1)) throw InvalidInput("hand-eye views: tag_decimate must be >= 1");
}

struct HandEyeViewCollector::Detector {
  fiducial::AprilTagDetector tags;
  explicit Detector(fiducial::AprilTagDetectorOptions options) : tags(std::move(options)) {}
};

HandEyeViewCollector::HandEyeViewCollector(model::MarkerDefinition board, HandEyeViewOptions options)
    : board_(std::move(board)), options_(options) {
  options_.validate();
  if (board_.tags.empty()) throw InvalidInput("hand-eye views: the board '" + board_.name + "' has no tags");
  fiducial::AprilTagDetectorOptions detector;
  detector.family = board_.family;
  detector.quad_decimate = options_.tag_decimate;
  detector_ = std::make_unique<Detector>(detector);
}

HandEyeViewCollector::~HandEyeViewCollector() = default;

void HandEyeViewCollector::addRobot(const sensors::RobotState& state) {
  if (state.base_from_ee.matrix().allFinite()) flange_.emplace_back(state.header.device_time_ns, state.base_from_ee);
}

void HandEyeViewCollector::addColor(const sensors::ColorFrame& frame) {
  ++color_frames_;
  const fiducial::MarkerPose pose = fiducial::estimateMarkerPose(detector_->tags.detect(frame.rgb), board_, frame.intrinsics);
  // Every tag of the board, unambiguous and well fitted: a view's pose is its average, so a poor one would stay in it.
  if (pose.status != fiducial::MarkerStatus::ok || pose.reprojection_px > options_.max_reprojection_px) return;
  detections_.push_back({frame.header.device_time_ns, pose.cam_from_marker, pose.reprojection_px});
}

std::vector<HandEyeView> HandEyeViewCollector::views() const {
  std::vector<std::pair<std::int64_t, Rigid3>> flange = flange_;
  std::sort(flange.begin(), flange.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<Detection> detections = detections_;
  std::sort(detections.begin(), detections.end(), [](const auto& a, const auto& b) { return a.device_time_ns < b.device_time_ns; });
  const auto window_ns = static_cast<std::int64_t>(options_.still_window_s * 1e9);
  // The flange at a frame when it held still over the window about it (samples on both sides, none moved).
  auto stillFlange = [&](std::int64_t t) -> std::optional<Rigid3> {
    const auto first = std::lower_bound(flange.begin(), flange.end(), t - window_ns, [](const auto& s, std::int64_t v) { return s.first < v; });
    const auto last = std::upper_bound(flange.begin(), flange.end(), t + window_ns, [](std::int64_t v, const auto& s) { return v < s.first; });
    if (first == last || first->first > t || std::prev(last)->first < t) return std::nullopt;
    for (auto it = first; it != last; ++it)
      if (geometry::translationDistance(it->second, first->second) > options_.still_mm ||
          geometry::rotationDistance(it->second, first->second) * kDeg > options_.still_deg)
        return std::nullopt;
    return first->second;
  };
  std::vector<HandEyeView> views;
  std::vector<Rigid3> flanges, boards;
  auto close = [&] {
    if (static_cast<int>(boards.size()) >= options_.min_frames_per_view) {
      views.back().frames = static_cast<int>(boards.size());
      views.back().base_from_ee = geometry::meanPose(flanges);
      views.back().cam_rgb_from_marker = geometry::meanPose(boards);
    } else if (!views.empty()) {
      views.pop_back();
    }
    flanges.clear();
    boards.clear();
  };
  for (const Detection& d : detections) {
    const std::optional<Rigid3> still = stillFlange(d.device_time_ns);
    if (!still) continue;
    const bool same_view = !flanges.empty() && geometry::translationDistance(*still, flanges.front()) <= options_.still_mm &&
                           geometry::rotationDistance(*still, flanges.front()) * kDeg <= options_.still_deg;
    if (!same_view) {
      if (!flanges.empty()) close();
      views.push_back({static_cast<double>(d.device_time_ns) * 1e-9, 0, {}, {}, 0});
    }
    flanges.push_back(*still);
    boards.push_back(d.cam_rgb_from_marker);
    views.back().reprojection_px = std::max(views.back().reprojection_px, d.reprojection_px);
    views.back().end_s = static_cast<double>(d.device_time_ns) * 1e-9;
  }
  if (!flanges.empty()) close();
  return views;
}

HandEyeViewResult HandEyeViewCollector::calibrate(const Rigid3& cam_from_cam_rgb, const geometry::CalibrationSigma& cam_rgb_sigma,
                                                  const robot::HandEyeOptions& options) const {
  HandEyeViewResult r;
  r.color_frames = color_frames_;
  r.boards_seen = static_cast<int>(detections_.size());
  r.views = views();
  for (const HandEyeView& v : r.views) r.still_frames += v.frames;
  if (r.boards_seen == 0)
    throw InvalidInput("hand-eye views: the board '" + board_.name + "' was not seen (well fitted) in any of " +
                       std::to_string(color_frames_) + " colour frames");
  std::vector<robot::HandEyePair> pairs;
  for (const HandEyeView& v : r.views) pairs.push_back({v.base_from_ee, cam_from_cam_rgb * v.cam_rgb_from_marker});
  try {
    r.calibration = robot::calibrateHandEye(pairs, options);
  } catch (const InvalidInput& e) {
    throw InvalidInput("hand-eye views: " + std::to_string(pairs.size()) + " still views of the board (" +
                       std::to_string(r.boards_seen) + " frames saw it) cannot calibrate: " + e.what());
  }
  const double n = static_cast<double>(pairs.size());
  const geometry::CalibrationSigma fit{std::max(0.2, 2 * r.calibration.rms_mm / std::sqrt(n)),
                                       std::max(0.05, 2 * r.calibration.rms_rad * kDeg / std::sqrt(n))};
  r.colour_chain = fit;
  r.predicted = {std::hypot(fit.mm, cam_rgb_sigma.mm), std::hypot(fit.deg, cam_rgb_sigma.deg)};
  return r;
}

BoardOnTheBase locateBoardOnTheBase(const std::vector<HandEyeView>& views, const Rigid3& ee_from_cam, const Rigid3& cam_from_cam_rgb,
                                    const geometry::CalibrationSigma& chain, int min_views, double max_spread_mm, double max_spread_deg) {
  if (static_cast<int>(views.size()) < min_views)
    throw InvalidInput("the board was seen in " + std::to_string(views.size()) + " still views, " + std::to_string(min_views) + " needed");
  std::vector<Rigid3> located;
  BoardOnTheBase b;
  for (const HandEyeView& v : views) {
    const Rigid3 cam_from_marker = cam_from_cam_rgb * v.cam_rgb_from_marker;
    located.push_back(v.base_from_ee * ee_from_cam * cam_from_marker);
    b.distance_mm += cam_from_marker.translation().norm() / static_cast<double>(views.size());
  }
  b.base_from_marker = geometry::meanPose(located);
  b.views = static_cast<int>(views.size());
  for (const Rigid3& p : located) {
    b.spread_mm += std::pow(geometry::translationDistance(p, b.base_from_marker), 2) / b.views;
    b.spread_deg += std::pow(geometry::rotationDistance(p, b.base_from_marker) * kDeg, 2) / b.views;
  }
  b.spread_mm = std::sqrt(b.spread_mm);
  b.spread_deg = std::sqrt(b.spread_deg);
  if (b.spread_mm > max_spread_mm || b.spread_deg > max_spread_deg)
    throw InvalidInput("the views place the board " + std::to_string(b.spread_mm) + " mm and " + std::to_string(b.spread_deg) +
                       " deg RMS apart (limits " + std::to_string(max_spread_mm) + " mm, " + std::to_string(max_spread_deg) +
                       " deg): the board moved, or the hand-eye calibration is not this camera mount's");
  const double n = std::sqrt(static_cast<double>(b.views));
  // Per axis: the spread is a 3-D RMS, a third of it on each axis.
  const double fit_mm = std::max(0.1, b.spread_mm / std::sqrt(3.0) / n), fit_deg = std::max(0.02, b.spread_deg / std::sqrt(3.0) / n);
  b.predicted.mm = std::sqrt(fit_mm * fit_mm + chain.mm * chain.mm + std::pow(chain.deg / kDeg * b.distance_mm, 2));
  b.predicted.deg = std::hypot(fit_deg, chain.deg);
  return b;
}

}  // namespace hipnav::navigation
