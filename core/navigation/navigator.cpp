// The navigation loop: trackers, anchoring, registration by touching fiducials, workflow and guidance.
#include "navigation/navigator.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "base/error.h"
#include "geometry/paired_point.h"

namespace hipnav::navigation {
namespace {

using geometry::Rigid3;
constexpr double kSimultaneousMs = 20;  // femur and drill poses this close in time make one tip sample

AnchoredTrackingOptions trackingOptions(const NavigatorOptions& o) {
  o.validate();
  AnchoredTrackingOptions t;
  t.ir_sensor = o.ir_sensor;
  t.ir_targets.push_back(o.femur_target);
  if (o.drill_target) t.ir_targets.push_back(*o.drill_target);
  if (!o.drill_target) t.image_markers.push_back(o.cube);
  if (!o.marker2.tags.empty()) t.image_markers.push_back(o.marker2);
  t.max_marker_reprojection_px = o.max_marker_reprojection_px;
  t.tag_decimate = o.tag_decimate;
  return t;
}


}  // namespace

void NavigatorOptions::validate() const {
  if (femur_source != guidance::FemurSource::ir_target)
    throw InvalidInput("navigation: the femur can only be tracked by its IR target so far (the depth camera's "
                       "registration is a later issue)");
  if (femur_target.spheres_mm.size() < 3)
    throw InvalidInput("navigation: the femur's IR target '" + femur_target.name + "' has " +
                       std::to_string(femur_target.spheres_mm.size()) + " spheres, 3 or more are needed");
  if (drill_target && drill_target->name == femur_target.name)
    throw InvalidInput("navigation: the drill's and the femur's IR targets have the same name '" + femur_target.name + "'");
  const std::string drill_marker = drill_target ? drill_target->name : cube.name;
  if (drill_calibration && drill_calibration->marker != drill_marker)
    throw InvalidInput("navigation: the drill calibration is for marker '" + drill_calibration->marker +
                       "', but the drill is tracked by '" + drill_marker + "'");
  if (!drill_target && cube.tags.empty()) throw InvalidInput("navigation: the drill's cube has no tags");
  for (const auto& [name, value] : {std::pair{"touch_window_s", touch_window_s}, {"touch_still_mm", touch_still_mm},
                                    {"touch_consistency_mm", touch_consistency_mm}, {"max_fre_mm", max_fre_mm},
                                    {"max_marker_reprojection_px", max_marker_reprojection_px}})
    if (!(value > 0)) throw InvalidInput(std::string("navigation: ") + name + " must be positive, not " + std::to_string(value));
}

Navigator::Navigator(const plan::Plan& plan, RigCalibration rig, NavigatorOptions options)
    : plan_(plan), target_(guidance::targetFromPlan(plan)), options_(std::move(options)),
      tracking_(std::move(rig), trackingOptions(options_)), workflow_(options_.femur_source) {
  if (options_.touch_fiducials.empty())
    for (const auto& f : plan_.fiducials) options_.touch_fiducials.push_back(f.name);
  for (const auto& name : options_.touch_fiducials) {
    const auto it = std::find_if(plan_.fiducials.begin(), plan_.fiducials.end(), [&](const auto& f) { return f.name == name; });
    if (it == plan_.fiducials.end()) throw InvalidInput("navigation: the plan has no fiducial '" + name + "' to touch");
    fiducials_mm_.push_back(it->position_mm);
  }
  if (fiducials_mm_.size() < 3) throw InvalidInput("navigation: registering the femur needs 3 or more fiducials to touch");
  if (options_.drill_calibration)
    tracking_.graph().setStaticTransform(drillMarkerName(), "drill", options_.drill_calibration->marker_from_drill);
  registration_.needed = fiducials_mm_.size();
}

Navigator::~Navigator() = default;

std::string Navigator::drillMarkerName() const {
  return options_.drill_target ? options_.drill_target->name : options_.cube.name;
}

std::vector<AnchoredTracking::Processed> Navigator::process(const std::string& stream, const sensors::FramePtr& frame) {
  const auto started = Clock::now();
  std::vector<AnchoredTracking::Processed> done = tracking_.process(stream, frame);
  if (frame) latest_ = std::max(latest_, hostTime(sensors::headerOf(*frame)));
  // A tip sample whenever the drill's marker or the femur's target moved.
  for (const auto& p : done) recordTip(hostTime(p.header));
  if (!done.empty()) processing_ms_ = toMilliseconds(Clock::now() - started);
  return done;
}

void Navigator::recordTip(TimePoint stamp) {
  if (!workflow_.registering() || registration_.registered) return;
  const geometry::FrameLookup tip =
      tracking_.graph().resolve(options_.femur_target.name, "drill", stamp, fromMilliseconds(kSimultaneousMs));
  if (!tip.ok()) return;
  if (!recent_tips_.empty() && recent_tips_.back().stamp >= stamp) return;  // another sensor's frame of this instant
  recent_tips_.push_back({tip.dst_from_src.translation(), stamp});
  while (recent_tips_.front().stamp < stamp - fromMilliseconds(options_.touch_window_s * 1e3)) recent_tips_.pop_front();
}

void Navigator::resetTouches() {
  touches_.clear();
  recent_tips_.clear();
  registration_.touched = 0;
}

guidance::CommandReply Navigator::takeTouch() {
  auto refuse = [](std::string message) { return guidance::CommandReply{false, std::move(message), ""}; };
  const std::size_t k = touches_.size();
  if (k >= fiducials_mm_.size()) return refuse("touch refused: every fiducial is taken");
  const std::string& name = options_.touch_fiducials[k];
  // The tip over the last window up to now (host clock): enough samples, the newest fresh, held still.
  std::vector<Eigen::Vector3d> tips;
  for (const auto& s : recent_tips_)
    if (s.stamp >= latest_ - fromMilliseconds(options_.touch_window_s * 1e3)) tips.push_back(s.tip_in_target);
  if (tips.size() < 5 || latest_ - recent_tips_.back().stamp > fromMilliseconds(target_.max_pose_age_ms))
    return refuse("touch refused: the tip and the femur's target are not both tracked (" + name + " not taken)");
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : tips) mean += p;
  mean /= static_cast<double>(tips.size());
  double ss = 0;
  for (const auto& p : tips) ss += (p - mean).squaredNorm();
  const double rms = std::sqrt(ss / static_cast<double>(tips.size()));
  if (rms > options_.touch_still_mm)
    return refuse("touch refused: the tip moved " + std::to_string(rms) + " mm RMS; hold it still on " + name);
  // Rigid motion keeps distances: the touch must be as far from the earlier ones as the plan's fiducials are.
  for (std::size_t j = 0; j < k; ++j) {
    const double misfit = std::abs((mean - touches_[j]).norm() - (fiducials_mm_[k] - fiducials_mm_[j]).norm());
    if (misfit > options_.touch_consistency_mm)
      return refuse("touch refused: " + std::to_string(misfit) + " mm off the plan's distance from " +
                    options_.touch_fiducials[j] + "; is the tip on " + name + "?");
  }
  touches_.push_back(mean);
  registration_.touched = touches_.size();
  registration_.message = "touched " + name;
  if (touches_.size() == fiducials_mm_.size()) finishRegistration();
  return {true, registration_.message, "touch"};
}

void Navigator::finishRegistration() {
  try {
    const geometry::PairedPointResult r = geometry::registerPairedPoints(fiducials_mm_, touches_);
    registration_.fre_mm = r.fre_mm;
    registration_.residuals_mm = r.residuals_mm;
    if (r.fre_mm > options_.max_fre_mm) {
      registration_.message = "registration refused: FRE " + std::to_string(r.fre_mm) + " mm above " +
                              std::to_string(options_.max_fre_mm) + " mm; touch the fiducials again";
      resetTouches();
      return;
    }
    registration_.registered = true;
    registration_.target_from_femur = r.fixed_from_moving;
    registration_.message = "femur registered to its IR target, FRE " + std::to_string(r.fre_mm) + " mm";
    tracking_.graph().setStaticTransform(options_.femur_target.name, "femur", r.fixed_from_moving);
  } catch (const InvalidInput& e) {
    registration_.message = std::string("registration failed: ") + e.what();
    resetTouches();
  }
}

guidance::WorkflowFacts Navigator::facts(TimePoint now) const {
  const Duration max_age = fromMilliseconds(target_.max_pose_age_ms);
  guidance::WorkflowFacts f;
  const auto robot = tracking_.statuses().find("robot");
  f.robot_connected = robot != tracking_.statuses().end() && robot->second.stamp && now - *robot->second.stamp <= max_age;
  const geometry::FrameGraph& graph = tracking_.graph();
  f.marker2_seen = graph.hasFrame(options_.marker2.name) && graph.resolve("anchor", options_.marker2.name, now, max_age).ok();
  f.marker1_seen = false;  // needs the depth camera's colour stream (the depth-camera path)
  f.femur_registered = registration_.registered;
  f.drill_calibrated = options_.drill_calibration.has_value();
  return f;
}

guidance::CommandReply Navigator::command(std::string_view text) {
  guidance::CommandReply reply = workflow_.handle(text, facts(latest_));
  if (reply.accepted && reply.action == "touch") {
    reply = takeTouch();
    workflow_.amendLastReply(reply);
    return reply;
  }
  if (reply.accepted && reply.action == "register") {
    resetTouches();
    registration_ = RegistrationStatus{};
    registration_.needed = fiducials_mm_.size();
    registration_.message = "rest the drill's tip on " + options_.touch_fiducials[0] + " and say 'touch'";
    tracking_.graph().removeTransform(options_.femur_target.name, "femur");
  }
  return reply;
}

NavigationUpdate Navigator::update(TimePoint now) const {
  NavigationUpdate u;
  u.stage = workflow_.stage();
  u.navigating = workflow_.navigating();
  u.registration = registration_;
  if (!registration_.registered && registration_.touched < options_.touch_fiducials.size())
    u.registration.next_fiducial = options_.touch_fiducials[registration_.touched];
  for (const auto& [name, status] : tracking_.statuses()) u.sources.push_back(status);
  u.processing_ms = processing_ms_;
  if (!u.navigating) {
    u.guidance.reason = std::string("not navigating: stage ") + std::to_string(static_cast<int>(u.stage)) + " (" +
                        guidance::stageDescription(u.stage) + ")";
    return u;
  }
  u.guidance = guidance::evaluateGuidance(target_, tracking_.graph(), now);
  if (!u.guidance.tracked()) {
    // Name the tracker that failed before the frame graph's view of it.
    for (const std::string& name : {options_.femur_target.name, drillMarkerName(), std::string("headset")}) {
      const auto it = tracking_.statuses().find(name);
      if (it == tracking_.statuses().end())
        u.guidance.reason = name + ": never seen; " + u.guidance.reason;
      else if (it->second.status != "ok")
        u.guidance.reason = name + ": " + it->second.status + (it->second.reason.empty() ? "" : " (" + it->second.reason + ")") +
                            "; " + u.guidance.reason;
    }
  }
  return u;
}

}  // namespace hipnav::navigation
