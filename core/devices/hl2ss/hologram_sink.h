// The guidance on the headset itself: a HologramSink keeps the hl2ss plugin's remote Unity scene (port 3816) in step
// with the streamed guidance, beside the OpenIGTLink server. The arrow's shaft (a cylinder) and head (a sphere at the
// tip) in the window's colours, the errors as text behind the arrow, the workflow's stage spoken when it changes; all
// in the world of the headset's sensor poses (our anchor), converted to the plugin's Unity frame: left-handed
// (z negated, rotation quaternion (-x, -y, z, w)), metres (viewer/unity_sample_aruco_pv.py, hl2ss 9a70fad2).
// The published plugin cannot take a mesh (load_mesh is not in its ProcessMessage), so the femur is not drawn.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "devices/hl2ss/unity_scene.h"
#include "geometry/rigid3.h"
#include "streaming/update.h"

namespace hipnav::devices::hl2ss {

struct HologramSinkOptions {
  std::string host = "127.0.0.1";
  std::uint16_t port = 3816;
  double stale_s = streaming::kMaxGuidanceAgeS;  // guidance older than this is shown grey
  double connect_timeout_s = 1.0, reply_timeout_s = 2.0;
  double first_backoff_s = 0.1, max_backoff_s = 2.0;
  bool text = true, speech = true;
  std::function<std::int64_t()> clock_ns;  // the steady clock (ns) that judges staleness; tests step their own
};

struct HologramSinkStatus {
  std::string status = "off";  // off, connecting, ok, lost
  std::string reason;
  std::uint64_t connections = 0, batches = 0, refused = 0;  // refused: commands the plugin answered 0
};

// The objects the sink keeps in the scene, by the plugin's keys.
struct HologramKeys {
  std::uint32_t shaft = 0, head = 0, text = 0;
};
// An object placed in our anchor frame (right-handed, mm) as the plugin's world transform (left-handed, m), with the
// primitive's local scale (m).
UnityTransform unityTransformOf(const geometry::Rigid3& anchor_from_object, const std::array<float, 3>& scale_m);
// The display list one update makes: where the arrow is (hidden without its pose), its colours (grey when `stale`),
// the errors or the reason as text, and the stage spoken when `speak`.
UnityCommandBuffer hologramBatch(const streaming::StreamUpdate& update, const HologramKeys& keys, bool stale, bool with_text, bool speak);
std::array<float, 4> unityColourOf(streaming::ArrowState state);

class HologramSink {
 public:
  explicit HologramSink(HologramSinkOptions options);
  ~HologramSink();
  HologramSink(const HologramSink&) = delete;
  HologramSink& operator=(const HologramSink&) = delete;

  void start();  // connects (and reconnects with backoff) on its own thread
  void stop();
  // The latest update wins: a batch in flight is never followed by more than one (the newest). Never blocks on the
  // network.
  void publish(const streaming::StreamUpdate& update);
  // Blocks until the newest update published so far is in the headset's scene (the plugin answered its batch), or
  // timeout_s passes; false on timeout. For tests that check the scene after each update.
  bool waitDelivered(double timeout_s) const;
  HologramSinkStatus status() const;

 private:
  void run(std::stop_token stop);
  void serve(std::stop_token stop);  // one connection, until it fails or stops
  std::int64_t now() const;

  HologramSinkOptions options_;
  mutable std::mutex mutex_;
  std::condition_variable_any changed_;
  std::optional<streaming::StreamUpdate> pending_;  // under mutex_
  std::int64_t last_publish_ns_ = 0;                // under mutex_
  std::uint64_t published_ = 0, delivered_ = 0;      // under mutex_: publish() calls, and the newest one shown
  mutable std::condition_variable delivered_changed_;
  HologramSinkStatus status_;                       // under mutex_
  std::jthread thread_;
};

}  // namespace hipnav::devices::hl2ss
