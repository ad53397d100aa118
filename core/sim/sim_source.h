// The live simulator: an OperatingRoom behind the Source interface, publishing every enabled stream at its rate.
#pragma once

#include <functional>

#include "sensors/source.h"
#include "sim/operating_room.h"

namespace hipnav::sim {

struct SimSourceOptions {
  bool realtime = true;     // pace frames by the wall clock (false: as fast as rendering goes, host time =
                            // simulated time, so offline recordings are the same on every run)
  double duration_s = 0;    // 0: the scenario's duration; the source finishes after it
  // Offline only: no frame leaves before its simulated time has passed on the wall clock since the start, and none
  // is skipped: real time while the machine keeps up, behind it when it does not (catching up in a burst after a
  // stall, which the frames' own clock does not see). With a lossless subscriber
  // (Overflow::block) the world then waits for the workstation: lockstep, what live tests on a loaded machine need.
  bool paced = false;
};

// Frames carry the simulated time as device time and the steady clock at publication as host time. Live, each
// stream renders on its own thread; when one falls behind real time, its due frames are skipped (their sequence
// numbers too), as a real sensor's frames are lost: the stream stays current rather than late. Offline, one thread
// publishes every frame in simulated-time order (paced or not). Frame content equals OperatingRoom::render*(sequence).
class SimSource : public sensors::Source {
 public:
  // Throws like OperatingRoom's constructor.
  explicit SimSource(Scenario scenario, SimSourceOptions options = {});
  ~SimSource() override;

  std::vector<sensors::StreamInfo> streams() const override;
  // Ground truth for evaluation and display only: trackers never read it (DESIGN.md, honesty rule).
  Truth truth(double t_s) const { return room_.truth(t_s); }
  // The simulated time of frame `sequence` of a stream (what its truth is evaluated at).
  double frameTime(const std::string& stream, std::uint64_t sequence) const;
  // The rig's fixed calibrations as a real workstation would have them on file (with their errors); the truth is
  // for evaluation only.
  const RigCalibration& calibration() const { return room_.publishedCalibration(); }
  const RigCalibration& trueCalibration() const { return room_.trueCalibration(); }
  // What the headset would say of itself (the hl2ss emulator): its pose with any frame, its ToF's rays.
  sensors::PoseRecord headsetPoseAt(double t_s, std::uint64_t sequence) const { return room_.headsetPoseAt(t_s, sequence); }
  std::shared_ptr<const sensors::UnprojectionMap> tofUnprojection() const { return room_.tofUnprojection(); }
  const sensors::PinholeIntrinsics& stereoIntrinsics() const { return room_.stereoIntrinsics(); }
  const sensors::PinholeIntrinsics& pvIntrinsics() const { return room_.pvIntrinsics(); }
  // The arm the workstation commands (scenario robot.control "workstation"), else nothing.
  std::shared_ptr<robot::RobotArm> liveArm() const { return room_.liveArm(); }
  std::uint64_t skippedFrames() const { return skipped_.load(); }
  // Offline only, before start(): called before each frame is rendered with the number published so far; it blocks
  // until the consumer has processed them all (false: stop). With it exactly one frame is in flight, so whatever the
  // consumer does in reply to a frame (an arm command) acts before the next one is rendered, at any load.
  using FrameGate = std::function<bool(std::uint64_t published, std::stop_token stop)>;
  void setFrameGate(FrameGate gate) { gate_ = std::move(gate); }

 protected:
  void run(std::stop_token stop) override;

 private:
  struct SimStream {
    std::string name;
    sensors::StreamKind kind;
    double rate_hz;
    sensors::Frame (OperatingRoom::*render)(std::uint64_t sequence);
    double offset_s = 0;                  // frame i is at offset_s + i / rate_hz ...
    std::uint64_t count = UINT64_MAX;     // frames in all
    std::vector<double> times;            // ... or at times[i] when given (events); count is then its size
    double time(std::uint64_t sequence) const {
      return times.empty() ? offset_s + static_cast<double>(sequence) / rate_hz : times[sequence];
    }
  };
  std::vector<SimStream> simStreams() const;

  OperatingRoom room_;
  SimSourceOptions options_;
  std::atomic<std::uint64_t> skipped_{0};
  FrameGate gate_;
};

}  // namespace hipnav::sim
