// A HoloLens 2 running hl2ss, emulated on the hl2ss ports (offset by port_base - 3800): each stream answers the
// requests the published server answers (modes 0, 1 and 2, profiles raw and H.26x), the remote configuration channel
// answers its version and clock queries, and frames pushed in are sent to every client of their stream, each with
// the pose in mode 1. What feeds it (the simulator: `hipnav-cli hl2ss-emulate`) is the caller's; faults can be
// injected per stream for the tests. Requests it cannot serve (the AHAT's Zdepth) close the connection, logged.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "base/tcp.h"
#include "devices/hl2ss/ahat.h"
#include "devices/hl2ss/pv.h"
#include "devices/hl2ss/unity_scene.h"
#include "devices/hl2ss/video_codec.h"
#include "devices/hl2ss/vlc.h"
#include "devices/hl2ss/voice.h"
#include "devices/hl2ss/wire.h"

namespace hipnav::devices::hl2ss {

struct EmulatorOptions {
  std::string bind_address = "127.0.0.1";
  std::uint16_t port_base = kDefaultPortBase;  // 0: every port chosen by the system (tests)
  // What the remote configuration reports: QPC to FILETIME, 100 ns; 0: now's FILETIME until setUtcOffsetTicks()
  // (the device's clock reads 0 until then).
  std::uint64_t utc_offset_ticks = 0;
  std::array<std::uint16_t, 4> version = {1, 0, 34, 0};  // the application version it reports (hl2ss 1.0.34.0)
};

// What a stream does wrong on purpose, from the next frame on.
struct StreamFault {
  bool stall = false;            // sends nothing (the connection stays open)
  bool truncate = false;         // the next packet loses its last half, then the connection closes
  bool corrupt = false;          // the next packet's payload size field says 1 GiB
  bool nan_pose = false;         // poses are NaN
  bool invalid_pose = false;     // poses are all zeros (the headset lost its tracking)
  bool short_calibration = false;  // calibration replies lose their last 4 bytes
};

class Emulator {
 public:
  explicit Emulator(EmulatorOptions options);
  ~Emulator();
  Emulator(const Emulator&) = delete;
  Emulator& operator=(const Emulator&) = delete;

  // Before start(): the sensors served, with what their calibration request answers.
  void addAhat(const AhatCalibration& calibration);
  void addVlc(Port camera, const VlcCalibration& calibration);
  // The PV camera at this resolution: its stream and its calibration (mode 2, answered with `calibration`) open once
  // a client has started the PV subsystem, as the server's do.
  void addPv(int width, int height, const PvCalibration& calibration);
  // Voice input (port 3815): say() recognises a phrase for every client that registered it.
  void addVoice();
  // The Unity message queue (port 3816) with the plugin's remote scene (unity_scene.h): each command applied and
  // answered as the plugin does; `on_batch` sees the scene after each batch the client sent (outside a display list),
  // under the emulator's lock (keep it short: --scene-out writes one line).
  void addUnityScene(std::function<void(const UnityScene&)> on_batch = {});
  // Listens on every added stream's port and the remote configuration's; throws net::NetworkError.
  void start();
  void stop();
  std::uint16_t port(Port stream) const;  // as bound
  bool serves(Port stream) const { return streams_.count(stream) > 0; }

  // To every client of the stream (every divisor-th frame), in the profile it asked for (raw, or H.264/H.265 by
  // libx264/libx265 at its bitrate, a key frame each second), with the pose in mode 1 (nothing: the all-zero pose of
  // an unlocated frame). A client whose socket does not take the frame within 2 s is dropped.
  void sendAhat(const AhatFrame& frame, std::uint64_t timestamp_ticks, const std::optional<geometry::Rigid3>& world_from_rig);
  void sendVlc(Port camera, const VlcFrame& frame, std::uint64_t timestamp_ticks, const std::optional<geometry::Rigid3>& world_from_rig);
  // world_from_pv in our camera convention; sent as the Windows camera's pose, as the headset sends it.
  void sendPv(const sensors::ImageU8& rgb, const PvMetadata& metadata, std::uint64_t timestamp_ticks, const std::optional<geometry::Rigid3>& world_from_pv);

  // A phrase heard at `start_ticks` (UTC FILETIME, 100 ns), answered at each voice client's next poll with its
  // index in that client's list; ignored by clients that did not register it.
  void say(const std::string& phrase, std::uint64_t start_ticks);
  std::size_t voiceClients() const;
  bool waitForVoiceClients(std::size_t n, double timeout_s) const;

  // The Unity scene now, and a wait for its n-th applied batch since start() (false on timeout).
  UnityScene unityScene() const;
  bool waitForUnityBatches(std::size_t n, double timeout_s) const;

  // Closes every client connection of a stream (a dropped stream; the client reconnects); for the Unity message
  // queue, every session (the headset app restarting).
  void disconnectClients(Port stream);
  void setFault(Port stream, const StreamFault& fault);
  // Frame clients connected now (a client that closed its end no longer counts).
  std::size_t clients(Port stream) const;
  // The device's clock (QPC) against UTC as the remote configuration reports it: set when the device's clock is
  // zeroed (the scenario starts); a client asks it when it connects.
  void setUtcOffsetTicks(std::uint64_t ticks);
  std::uint64_t utcOffsetTicks() const;
  // Blocks until a client has opened a sensor stream or registered for voice input (false on timeout): what the
  // emulator waits for before its scenario starts.
  bool waitForFirstClient(double timeout_s) const;
  // Frames queued for the stream's clients since start(), one per client (a test knows which frame can arrive).
  std::uint64_t framesQueued(Port stream) const;
  // Blocks until the stream has accepted its n-th frame client since start() (reconnections count), or timeout_s
  // passes; false on timeout.
  bool waitForAccepted(Port stream, std::size_t n, double timeout_s) const;

 private:
  struct Client;
  struct Stream;
  void acceptLoop(Stream& stream, std::stop_token stop);
  // A session channel (remote configuration, voice): each connection served on its own thread until stopped.
  void acceptSessions(net::TcpListener& listener, void (Emulator::*serve)(net::TcpStream, std::stop_token), std::stop_token stop);
  void serveConnection(Stream& stream, net::TcpStream connection);
  bool servePvControl(Stream& stream, net::TcpStream& connection, std::uint8_t first);  // true: handled (subsystem, calibration)
  void serveRemoteConfiguration(net::TcpStream connection, std::stop_token stop);
  void serveVoice(net::TcpStream connection, std::stop_token stop);
  void serveUnity(net::TcpStream connection, std::stop_token stop);
  // A frame's payload for one client: made once for the raw-profile clients (nullptr), and by each H.26x client's
  // own encoder (a stream's key frames and references are its connection's, as on the headset).
  using PayloadOf = std::function<std::vector<std::uint8_t>(VideoEncoder* encoder)>;
  void send(Port stream, const PayloadOf& payload_of, std::uint64_t timestamp_ticks, const std::optional<geometry::Rigid3>& pose);
  Stream& stream(Port port) const;
  static void dropClosed(Stream& stream);  // under mutex_

  EmulatorOptions options_;
  std::map<Port, std::unique_ptr<Stream>> streams_;
  std::unique_ptr<net::TcpListener> rc_listener_;
  std::unique_ptr<net::TcpListener> voice_listener_;
  bool voice_ = false;
  std::unique_ptr<net::TcpListener> unity_listener_;
  bool unity_ = false;
  std::function<void(const UnityScene&)> on_unity_batch_;
  UnityScene unity_scene_;          // under mutex_
  std::size_t unity_batches_ = 0;   // under mutex_
  std::atomic<std::uint64_t> unity_drops_{0};  // disconnectClients(unity_message_queue) ends the sessions
  struct VoiceClient {
    std::vector<std::string> phrases;
    std::vector<VoiceResult> pending;
  };
  std::vector<std::shared_ptr<VoiceClient>> voice_clients_;  // under mutex_
  std::vector<std::jthread> threads_;
  mutable std::mutex mutex_;
  mutable std::condition_variable changed_;
  bool started_ = false;
};

}  // namespace hipnav::devices::hl2ss
