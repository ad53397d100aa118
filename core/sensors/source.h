// The device interface shared by simulated, replayed and real sources: one lifecycle, a thread owned by the base,
// and one latest-wins queue per stream and subscriber.
#pragma once

#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <stop_token>
#include <string>
#include <thread>
#include <vector>

#include "sensors/frames.h"
#include "sensors/latest_queue.h"

namespace hipnav::sensors {

enum class SourceState { stopped, running, finished, failed };
const char* sourceStateName(SourceState state);

struct StreamInfo {
  std::string name;  // unique within a source, e.g. "tof", "depth", "pv"
  StreamKind kind = StreamKind::event;
  double nominal_rate_hz = 0;
};

// A frame as delivered to subscribers: which stream it came from, and the shared frame.
struct StreamFrame {
  std::string stream;
  FramePtr frame;
};
using FrameQueue = LatestQueue<StreamFrame>;

// A device connection's own state (a live headset's stream: connected, lost, ...), beside the frames it gives.
struct DeviceStatus {
  std::string name;    // e.g. "hl2ss ahat"
  std::string status;  // ok, connecting, lost, bad_calibration, ...
  std::string reason;  // why not ok, or what is worth knowing (the clock offset)
};

struct StreamStatistics {
  std::uint64_t published = 0;
  std::uint64_t dropped = 0;  // summed over the stream's subscribers
};

class Source {
 public:
  virtual ~Source();
  Source(const Source&) = delete;
  Source& operator=(const Source&) = delete;

  virtual std::vector<StreamInfo> streams() const = 0;

  // A new queue receiving the stream's frames from now on; closed when the source stops or finishes (subscribe
  // again after a restart). Dropping the queue unsubscribes. Throws InvalidInput for an unknown stream.
  std::shared_ptr<FrameQueue> subscribe(const std::string& stream, size_t capacity = 2,
                                        Overflow overflow = Overflow::drop_oldest);
  // Every frame of every stream, in publication order (recorders use this).
  std::shared_ptr<FrameQueue> subscribeAll(size_t capacity = 64, Overflow overflow = Overflow::drop_oldest);

  // Starts the acquisition thread (no effect when running). stop() asks it to end and joins it; queues are closed.
  void start();
  void stop();
  SourceState state() const { return state_.load(); }
  std::string failureMessage() const;
  StreamStatistics statistics(const std::string& stream) const;
  // The device's connections as of now (thread-safe); none for simulated and replayed sources.
  virtual std::vector<DeviceStatus> deviceStatuses() const { return {}; }

 protected:
  Source() = default;
  // The acquisition loop, on the thread the base owns. Return when `stop` is requested or the data ends (the
  // state becomes finished). An exception thrown here becomes the failed state with its message; it never
  // leaves the thread.
  virtual void run(std::stop_token stop) = 0;
  // Called by run(): stamps nothing, copies nothing; fans the frame out to the stream's subscribers.
  void publish(const std::string& stream, FramePtr frame);
  // Call at the start of a destructor of a derived class, so run() never outlives the members it uses.
  void stopAndJoin();

 private:
  struct Subscriber {
    std::string stream;  // empty: all streams
    std::shared_ptr<FrameQueue> queue;
  };
  void closeQueues();

  mutable std::mutex mutex_;
  std::vector<Subscriber> subscribers_;
  std::map<std::string, std::uint64_t> published_;
  std::atomic<SourceState> state_{SourceState::stopped};
  std::string failure_;
  std::jthread thread_;
};

}  // namespace hipnav::sensors
