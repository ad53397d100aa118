// A navigation session running live: a Source's frames go through a Navigator on a worker thread, and observers
// (the workstation window, a streaming loop) read the latest snapshot and give workflow commands from their own
// threads. The Navigator is used under one mutex, so a command never races a frame.
#pragma once

#include <array>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "base/time.h"
#include "geometry/rigid3.h"
#include "navigation/navigator.h"
#include "navigation/view_keeper.h"
#include "sensors/source.h"

namespace hipnav::navigation {

// The command an operator would give next to move the workflow on as soon as it can succeed (placed, align,
// select_roi about the depth image's centre, register, next, link, navigate), or nothing. For demos and unattended
// runs.
std::optional<std::string> automaticCommand(const Navigator& navigator);
constexpr double kAutomaticRoiRadiusMm = 70;

struct LiveSessionOptions {
  bool auto_operate = false;    // give automaticCommand() as each stage allows it
  double snapshot_rate_hz = 60; // the snapshot is refreshed at most this often (and after every command)
  std::size_t queue_capacity = 64;  // frames waiting for the navigator; the oldest is dropped beyond it
  std::size_t log_capacity = 500;   // log lines kept for takeLog()
  // The steady clock the session reads (empty: Clock::now); tests step it to judge ages exactly.
  std::function<TimePoint()> clock;
  // The session's clock is the newest frame's host time, then (once the source has ended) the steady clock from
  // there: for a source that renders every frame as fast as it can (a simulation, an unpaced replay), whose ages
  // must be judged in the frames' time whatever the machine's load. Not for live sources: one that stalls while
  // running does not age.
  bool frame_clock = false;
  // The source waits for the navigator instead of losing frames to a full queue (Overflow::block). With a paced
  // offline simulator and the frame clock: lockstep, the simulated world advancing only as fast as the workstation
  // keeps up, so what a test measures in simulated time does not depend on the machine's load.
  bool lossless = false;
  void validate() const;        // throws InvalidInput
};

struct StreamRate {
  std::string stream;
  double rate_hz = 0;  // frames processed over the last second
  std::uint64_t frames = 0;
};

// What the observers show. Poses are looked up at `now` with the plan's max pose age: a stale one is absent.
struct SessionSnapshot {
  TimePoint now{};                 // the host time the state was judged at (the newest frame's)
  double session_s = 0;            // since the first frame
  NavigationUpdate update;
  std::array<bool, guidance::kStageCount> stage_needed{};  // by the femur source (the IR path skips 1, 2, 3, 5)
  std::optional<geometry::Rigid3> anchor_from_femur, anchor_from_drill;
  std::map<std::string, geometry::Rigid3> anchor_from;  // every fresh thing the graph reaches from the anchor
  std::map<std::string, TimePoint> pose_oldest;         // the stamp of the oldest measured edge behind each
  std::vector<StreamRate> rates;
  sensors::SourceState source_state = sensors::SourceState::stopped;
  std::string source_failure;
  std::vector<sensors::DeviceStatus> devices;  // a live device's connections (judged when the snapshot is read)
  double newest_frame_age_ms = 0;          // wall time since the newest frame arrived
  std::uint64_t frames = 0, dropped = 0;  // processed; dropped by the queue because the navigator was behind
  sensors::FramePtr latest_depth;          // the depth camera's newest frame (its cam frame), for display
  std::shared_ptr<const CameraFemurView> camera_view;  // the depth path's newest tracked depth frame
  std::optional<guidance::RegionOfInterest> roi;       // the operator's region of interest (depth path)
  // femur_from_drill when both are fresh (what the 3-D view draws in the femur frame)
  std::optional<geometry::Rigid3> femurFromDrill() const;
  std::optional<geometry::Rigid3> femurFrom(const std::string& thing) const;
};

struct LogLine {
  double session_s = 0;
  std::string text;
};

class LiveSession {
 public:
  // Takes both; the source is started by start(). Throws InvalidInput for bad options.
  LiveSession(std::unique_ptr<sensors::Source> source, std::unique_ptr<Navigator> navigator, LiveSessionOptions options = {});
  ~LiveSession();  // stops
  LiveSession(const LiveSession&) = delete;
  LiveSession& operator=(const LiveSession&) = delete;

  // The depth path with an arm the workstation commands: keep the camera's view free (before start()).
  void setViewKeeper(std::unique_ptr<ViewKeeper> keeper) { keeper_ = std::move(keeper); }
  // Called on the worker thread with each refreshed snapshot (at most snapshot_rate_hz, in the session's clock),
  // outside the navigator's lock: it may give commands. An observer in lockstep sees every state this way, where a
  // timer on the wall clock would sample them at the machine's mercy. Before start(). It must not call stop() (its
  // own thread) nor throw (the worker would end the program).
  void setRefreshHook(std::function<void(const SessionSnapshot&)> hook) { refresh_hook_ = std::move(hook); }
  void start();
  void stop();  // the source and the worker; idempotent
  bool finished() const;  // the source ended (or failed) and the worker has processed every frame
  // Blocks until the worker has processed `frames` frames (and refreshed after the last); false when `stop` is
  // requested or the session stops first. For a simulator in lockstep (SimSource::setFrameGate).
  bool waitProcessed(std::uint64_t frames, std::stop_token stop);

  guidance::CommandReply command(const std::string& text, const std::string& from = "operator");
  // The latest state; when the worker has not refreshed it lately (no frames), judged again now, so a session
  // whose frames stopped turns not tracked instead of keeping its last green.
  // Ages are judged again at the moment of reading: nothing in it is older than the plan's max pose age then.
  SessionSnapshot snapshot();
  // The state judged now after the frame being processed (waits for the navigator): for a caller that steps the
  // clock and has waited for the frames it sent (tests).
  SessionSnapshot judgedSnapshot();
  std::vector<LogLine> takeLog();
  double maxPoseAgeMs() const { return max_pose_age_ms_; }
  // For a recorder to subscribe to (it receives the frames from then on).
  sensors::Source& source() { return *source_; }

 private:
  void run(std::stop_token stop);
  void processLocked(const sensors::StreamFrame& item);  // navigator_mutex_ held
  void refreshLocked(TimePoint now);  // navigator_mutex_ held
  TimePoint judgedNowLocked() const;  // what the host clock reads now (see clock_offset_)
  TimePoint wallNow() const;          // options_.clock or the steady clock
  // Removes from `s` every pose, and the guidance, resting on a measurement older than the max age at `read_now`.
  void dropStale(SessionSnapshot& s, TimePoint read_now) const;
  void logLocked(const std::string& text);

  std::unique_ptr<sensors::Source> source_;
  std::unique_ptr<Navigator> navigator_;
  std::unique_ptr<ViewKeeper> keeper_;
  std::function<void(const SessionSnapshot&)> refresh_hook_;
  std::shared_ptr<const CameraFemurView> kept_view_;  // the last depth frame the keeper saw
  LiveSessionOptions options_;
  double max_pose_age_ms_ = 100;  // the plan's, set before any thread starts
  std::shared_ptr<sensors::FrameQueue> queue_;
  std::jthread worker_;
  std::atomic<bool> worker_done_{false};
  std::mutex processed_mutex_;
  std::condition_variable_any processed_changed_;
  std::uint64_t processed_ = 0;  // frames the worker has finished with (under processed_mutex_)
  // The frame clock (LiveSessionOptions::frame_clock): the newest frame's host time, and the steady time it ended.
  std::atomic<std::int64_t> frame_clock_ns_{0};
  std::atomic<std::int64_t> frame_clock_end_ns_{0};
  std::atomic<bool> frame_clock_ended_{false};

  mutable std::mutex navigator_mutex_;  // the navigator, the counters and the log
  std::optional<TimePoint> first_frame_;
  TimePoint last_frame_wall_{};  // steady clock when the newest frame was taken from the queue
  Duration clock_offset_{};      // the smallest (arrival - host time) seen: 0 live, the pacing offset in a replay
  sensors::FramePtr latest_depth_;
  std::map<std::string, std::deque<TimePoint>> arrivals_;  // per stream, the last second (steady clock)
  std::map<std::string, std::uint64_t> frame_counts_;
  std::uint64_t frames_ = 0;
  std::string last_registration_message_, last_drill_calibration_message_;
  std::string last_auto_refusal_;  // an automatic command refused, logged once until something else happens
  std::deque<LogLine> log_;

  mutable std::mutex snapshot_mutex_;
  SessionSnapshot snapshot_;
  TimePoint last_refresh_{};
  TimePoint newest_frame_wall_{};  // last_frame_wall_ as of the snapshot
};

}  // namespace hipnav::navigation
