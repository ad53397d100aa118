#include "navigation/live_session.h"

#include <cmath>
#include <iomanip>
#include <sstream>

#include <nlohmann/json.hpp>

#include "base/error.h"

namespace hipnav::navigation {

std::optional<std::string> automaticCommand(const Navigator& navigator) {
  const guidance::Workflow& w = navigator.workflow();
  if (w.navigating()) return std::nullopt;
  const guidance::WorkflowFacts facts = navigator.facts(navigator.latestFrameTime());
  using guidance::Stage;
  if (w.stage() == Stage::place_camera && facts.robot_connected) return "placed";
  if (w.stage() == Stage::align_headset && facts.marker2_seen) return "align";
  if (w.stage() == Stage::select_roi) {
    // The camera was placed aiming at the femoral head (stage 1): the region about the image centre.
    const auto roi = navigator.roiAtImageCentre(kAutomaticRoiRadiusMm);
    if (!roi) return std::nullopt;
    std::ostringstream command;
    command << std::fixed << std::setprecision(1) << "select_roi " << roi->centre_mm.x() << ' ' << roi->centre_mm.y() << ' '
            << roi->centre_mm.z() << ' ' << roi->radius_mm;
    return command.str();
  }
  if (w.stage() == Stage::link_marker1 && facts.marker1_seen) return "link";
  if (w.stage() == guidance::Stage::register_femur && !w.registering()) return "register";
  if (w.stage() == guidance::Stage::register_femur && facts.femur_registered) return "next";
  if (w.stage() == guidance::Stage::navigate && facts.drill_calibrated) return "navigate";
  return std::nullopt;
}

void LiveSessionOptions::validate() const {
  if (!(snapshot_rate_hz > 0 && snapshot_rate_hz <= 1000)) throw InvalidInput("live session: snapshot_rate_hz must be in (0, 1000]");
  if (queue_capacity == 0) throw InvalidInput("live session: queue_capacity must be at least 1");
}

std::optional<geometry::Rigid3> SessionSnapshot::femurFrom(const std::string& thing) const {
  const auto it = anchor_from.find(thing);
  if (!anchor_from_femur || it == anchor_from.end()) return std::nullopt;
  return anchor_from_femur->inverse() * it->second;
}

std::optional<geometry::Rigid3> SessionSnapshot::femurFromDrill() const { return femurFrom("drill"); }

LiveSession::LiveSession(std::unique_ptr<sensors::Source> source, std::unique_ptr<Navigator> navigator, LiveSessionOptions options)
    : source_(std::move(source)), navigator_(std::move(navigator)), options_(options) {
  options_.validate();
  if (!source_ || !navigator_) throw InvalidInput("live session: a source and a navigator are needed");
  max_pose_age_ms_ = navigator_->maxPoseAgeMs();
  queue_ = source_->subscribeAll(options_.queue_capacity, options_.lossless ? sensors::Overflow::block : sensors::Overflow::drop_oldest);
}

LiveSession::~LiveSession() { stop(); }

void LiveSession::start() {
  if (worker_.joinable()) return;
  worker_ = std::jthread([this](std::stop_token stop) { run(stop); });
  source_->start();
}

void LiveSession::stop() {
  source_->stop();  // closes the queue: the worker drains it and ends
  if (worker_.joinable()) {
    worker_.request_stop();
    worker_.join();
  }
}

bool LiveSession::finished() const { return worker_done_.load(); }

void LiveSession::logLocked(const std::string& text) {
  const double t = first_frame_ ? toSeconds(navigator_->latestFrameTime() - *first_frame_) : 0.0;
  log_.push_back({t, text});
  while (log_.size() > options_.log_capacity) log_.pop_front();
}

guidance::CommandReply LiveSession::command(const std::string& text, const std::string& from) {
  std::lock_guard lock(navigator_mutex_);
  guidance::CommandReply reply = navigator_->command(text);
  logLocked(from + " " + text + ": " + (reply.accepted ? "accepted" : "refused") + " (" + reply.message + ")");
  if (first_frame_) refreshLocked(judgedNowLocked());
  return reply;
}

std::vector<LogLine> LiveSession::takeLog() {
  std::lock_guard lock(navigator_mutex_);
  std::vector<LogLine> lines(log_.begin(), log_.end());
  log_.clear();
  return lines;
}

TimePoint LiveSession::judgedNowLocked() const {
  // The host clock as it reads now: the wall clock less the smallest offset any frame arrived with. A frame that
  // waited in the queue behind others is judged at its age, not at its own time; a source that stopped ages.
  return std::max(navigator_->latestFrameTime(), wallNow() - clock_offset_);
}

SessionSnapshot LiveSession::snapshot() {
  bool old;
  {
    std::lock_guard lock(snapshot_mutex_);
    old = wallNow() - last_refresh_ > fromMilliseconds(2000.0 / options_.snapshot_rate_hz);
  }
  if (old) {
    // Never waits for a frame being processed: the caller is the GUI or the streaming loop.
    std::unique_lock lock(navigator_mutex_, std::try_to_lock);
    if (lock.owns_lock() && first_frame_) refreshLocked(judgedNowLocked());
  }
  std::lock_guard lock(snapshot_mutex_);
  SessionSnapshot s = snapshot_;
  const TimePoint wall = wallNow();
  s.newest_frame_age_ms = s.frames ? toMilliseconds(wall - newest_frame_wall_) : 0.0;
  // Judged again at read time: a pose that was fresh at the last refresh may have aged past the plan's limit since.
  if (s.frames > 0) dropStale(s, s.now + (wall - last_refresh_));
  // The navigator is busy and the state has not been judged for longer than a pose may be old: nothing shown as
  // tracked rests on it.
  if (toMilliseconds(wall - last_refresh_) > max_pose_age_ms_ && s.frames > 0) {
    s.update.guidance = guidance::GuidanceState{};
    s.update.guidance.reason = "no state for " + std::to_string(static_cast<int>(toMilliseconds(wall - last_refresh_))) +
                               " ms (the navigator is behind)";
    s.anchor_from.clear();
    s.anchor_from_femur.reset();
    s.anchor_from_drill.reset();
  }
  s.source_state = source_->state();
  s.source_failure = source_->failureMessage();
  s.devices = source_->deviceStatuses();
  s.dropped = queue_->dropped();
  return s;
}

SessionSnapshot LiveSession::judgedSnapshot() {
  {
    std::lock_guard lock(navigator_mutex_);
    if (first_frame_) refreshLocked(judgedNowLocked());
  }
  return snapshot();
}

TimePoint LiveSession::wallNow() const {
  if (options_.clock) return options_.clock();
  if (!options_.frame_clock) return Clock::now();
  const TimePoint frame_time{std::chrono::duration_cast<Duration>(std::chrono::nanoseconds(frame_clock_ns_.load()))};
  if (!frame_clock_ended_) return frame_time;
  return frame_time + (Clock::now() - TimePoint(std::chrono::duration_cast<Duration>(std::chrono::nanoseconds(frame_clock_end_ns_.load()))));
}

void LiveSession::dropStale(SessionSnapshot& s, TimePoint read_now) const {
  const TimePoint oldest_allowed = read_now - fromMilliseconds(max_pose_age_ms_);
  for (auto it = s.anchor_from.begin(); it != s.anchor_from.end();) {
    const auto stamp = s.pose_oldest.find(it->first);
    if (stamp != s.pose_oldest.end() && stamp->second < oldest_allowed) it = s.anchor_from.erase(it);
    else ++it;
  }
  if (!s.anchor_from.count("femur")) s.anchor_from_femur.reset();
  if (!s.anchor_from.count("drill")) s.anchor_from_drill.reset();
  const guidance::GuidanceState& g = s.update.guidance;
  if (g.oldest_input && *g.oldest_input < oldest_allowed) {
    const double age_ms = toMilliseconds(read_now - *g.oldest_input);
    s.update.guidance = guidance::GuidanceState{};
    s.update.guidance.reason = "a pose is " + std::to_string(static_cast<int>(age_ms)) + " ms old (limit " +
                               std::to_string(static_cast<int>(max_pose_age_ms_)) + " ms)";
  }
  s.now = std::max(s.now, read_now);
}

void LiveSession::refreshLocked(TimePoint now) {
  SessionSnapshot s;
  s.now = now;
  s.session_s = first_frame_ ? toSeconds(now - *first_frame_) : 0.0;
  s.update = navigator_->update(now);
  for (int i = 0; i < guidance::kStageCount; ++i)
    s.stage_needed[static_cast<std::size_t>(i)] = navigator_->workflow().needed(static_cast<guidance::Stage>(i + 1));
  const geometry::FrameGraph& graph = navigator_->frames();
  const Duration max_age = fromMilliseconds(max_pose_age_ms_);
  if (graph.hasFrame("anchor")) {
    for (const std::string& name : graph.frames()) {
      if (name == "anchor") continue;
      const geometry::FrameLookup l = graph.resolve("anchor", name, now, max_age);
      if (!l.ok()) continue;
      s.anchor_from.emplace(name, l.dst_from_src);
      if (l.oldest) s.pose_oldest.emplace(name, *l.oldest);
    }
  }
  if (auto it = s.anchor_from.find("femur"); it != s.anchor_from.end()) s.anchor_from_femur = it->second;
  if (auto it = s.anchor_from.find("drill"); it != s.anchor_from.end()) s.anchor_from_drill = it->second;
  const TimePoint wall = wallNow();
  for (auto& [stream, times] : arrivals_) {
    while (!times.empty() && wall - times.front() > std::chrono::seconds(1)) times.pop_front();
    s.rates.push_back({stream, static_cast<double>(times.size()), frame_counts_[stream]});
  }
  s.frames = frames_;
  s.latest_depth = latest_depth_;
  s.camera_view = navigator_->cameraView();
  s.roi = navigator_->workflow().roi();
  std::lock_guard lock(snapshot_mutex_);
  snapshot_ = std::move(s);
  last_refresh_ = wall;
  newest_frame_wall_ = last_frame_wall_;
}

void LiveSession::run(std::stop_token stop) {
  const Duration refresh_period = fromMilliseconds(1000.0 / options_.snapshot_rate_hz);
  auto notify = [this](bool refreshed) {
    if (refreshed && refresh_hook_) refresh_hook_(snapshot());
  };
  while (true) {
    std::optional<sensors::StreamFrame> item = queue_->pop(std::chrono::milliseconds(20));
    if (!item && (queue_->closed() || stop.stop_requested())) break;
    bool refreshed = false;
    {
      std::lock_guard lock(navigator_mutex_);
      if (item) processLocked(*item);
      // Without a frame the state still ages (a source that went quiet must turn the guidance grey).
      if (first_frame_ && wallNow() - last_refresh_ >= refresh_period) {
        refreshLocked(judgedNowLocked());
        refreshed = true;
      }
    }
    notify(refreshed);
    if (item) {
      std::lock_guard lock(processed_mutex_);
      ++processed_;
      processed_changed_.notify_all();
    }
  }
  {
    std::lock_guard lock(navigator_mutex_);
    if (first_frame_) refreshLocked(judgedNowLocked());
    frame_clock_end_ns_ = std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch()).count();
    frame_clock_ended_ = true;  // from here the frame clock runs on: a session whose frames stopped ages
  }
  notify(first_frame_.has_value());
  worker_done_ = true;
  std::lock_guard lock(processed_mutex_);
  processed_changed_.notify_all();
}

bool LiveSession::waitProcessed(std::uint64_t frames, std::stop_token stop) {
  std::unique_lock lock(processed_mutex_);
  return processed_changed_.wait(lock, stop, [&] { return processed_ >= frames || worker_done_.load(); }) && !worker_done_.load();
}

void LiveSession::processLocked(const sensors::StreamFrame& item) {
  const TimePoint host = hostTime(sensors::headerOf(*item.frame));
  if (options_.frame_clock)
    frame_clock_ns_ = std::max<std::int64_t>(frame_clock_ns_, std::chrono::duration_cast<std::chrono::nanoseconds>(host.time_since_epoch()).count());
  last_frame_wall_ = wallNow();
  if (!first_frame_ || last_frame_wall_ - host < clock_offset_) clock_offset_ = last_frame_wall_ - host;
  if (!first_frame_) first_frame_ = host;
  // The headset's voice commands arrive as {"command": "..."} events among the frames.
  if (const auto* event = std::get_if<sensors::EventRecord>(item.frame.get()); event && event->type == "command") {
    const nlohmann::json j = nlohmann::json::parse(event->json, nullptr, false);
    if (j.is_object() && j.contains("command") && j["command"].is_string()) {
      const std::string text = j["command"].get<std::string>();
      const guidance::CommandReply reply = navigator_->command(text);
      logLocked(item.stream + " " + text + ": " + (reply.accepted ? "accepted" : "refused") + " (" + reply.message + ")");
    } else {
      logLocked(item.stream + ": a command event without a command string was ignored");
    }
  }
  navigator_->process(item.stream, item.frame);
  if (keeper_) {
    if (auto view = navigator_->cameraView(); view && view != kept_view_) {
      kept_view_ = view;
      if (std::optional<std::string> line = keeper_->update(*view)) logLocked("robot: " + *line);
    }
  }
  ++frames_;
  ++frame_counts_[item.stream];
  arrivals_[item.stream].push_back(last_frame_wall_);
  if (std::holds_alternative<sensors::DepthFrame>(*item.frame)) latest_depth_ = item.frame;
  const NavigationUpdate update = navigator_->update(navigator_->latestFrameTime());
  if (update.registration.message != last_registration_message_) {
    last_registration_message_ = update.registration.message;
    if (!last_registration_message_.empty()) logLocked("registration: " + last_registration_message_);
  }
  if (update.drill_calibration != last_drill_calibration_message_) {
    last_drill_calibration_message_ = update.drill_calibration;
    logLocked(last_drill_calibration_message_);
  }
  if (options_.auto_operate) {
    if (std::optional<std::string> next = automaticCommand(*navigator_)) {
      const guidance::CommandReply reply = navigator_->command(*next);
      const std::string line = "auto " + *next + ": " + (reply.accepted ? "accepted" : "refused") + " (" + reply.message + ")";
      // A refusal comes again at every frame until the stage allows the command: once in the log is enough.
      if (reply.accepted || line != last_auto_refusal_) logLocked(line);
      last_auto_refusal_ = reply.accepted ? "" : line;
    }
  }
}

}  // namespace hipnav::navigation
