// A HoloLens 2 running hl2ss as a Source: the AHAT depth and active brightness as our ToF frames ("tof"), each
// frame's rig-to-world pose as the headset's pose ("headset", anchor_from_holo: hl2ss's world is our anchor, its rig
// our holo frame), with the device's calibration and clock, and the wearer's spoken commands ("voice"). Every stream reconnects by itself with backoff; one
// silent for stall_s is `lost` at once (statuses() judges the age when asked, on the options' clock) and reopened.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "base/tcp.h"
#include "devices/hl2ss/ahat.h"
#include "devices/hl2ss/voice.h"
#include "devices/hl2ss/wire.h"
#include "sensors/source.h"

namespace hipnav::devices::hl2ss {

struct Hl2ssSourceOptions {
  std::string host = "127.0.0.1";
  std::uint16_t port_base = kDefaultPortBase;
  std::map<Port, std::uint16_t> ports;  // overrides of port_base's (an emulator on ports the system chose)
  double stall_s = 0.2;                 // a stream without a packet this long is lost
  double connect_timeout_s = 1.0;
  double first_backoff_s = 0.1, max_backoff_s = 2.0;  // between reconnection attempts, doubling
  // Voice input (port 3815): the workflow's phrases registered, what is recognised published on "voice" as the
  // command events the window and the recordings take; results less sure than max_voice_confidence (0 high, 1
  // medium, 2 low) are dropped.
  bool voice = true;
  double voice_poll_s = 0.1;
  std::uint32_t max_voice_confidence = 1;
  // The workstation's steady clock (ns) that stamps arrivals and judges stalls; tests step their own.
  std::function<std::int64_t()> clock_ns;
};

// "hl2ss:HOST[:PORT_BASE]" (the sources' command-line spelling); throws InvalidInput naming what is wrong.
bool isHl2ssSpec(const std::string& spec);
Hl2ssSourceOptions parseHl2ssSpec(const std::string& spec);

// What the headset says of itself before any frame: the AHAT's calibration and the clock's offset.
struct Hl2ssDeviceInfo {
  std::uint64_t utc_offset_ticks = 0;
  AhatCalibration ahat;
  geometry::Rigid3 holo_from_tof;  // the AHAT extrinsics' inverse, mm
};
// Asks the headset (the remote configuration, then the AHAT calibration); throws net::NetworkError when it does
// not answer in time, InvalidInput when the calibration is malformed.
Hl2ssDeviceInfo fetchHl2ssDeviceInfo(const Hl2ssSourceOptions& options);

// One hl2ss stream as the workstation sees it.
struct Hl2ssStreamStatus {
  std::string name;          // "ahat"
  std::string status;        // connecting, ok, lost, bad_calibration, bad_packet
  std::string reason;
  std::uint64_t frames = 0, not_located = 0, bad_packets = 0, connections = 0;
  std::optional<std::int64_t> last_packet_ns;  // on the options' clock
  // Arrival minus capture (the device's timestamp through the remote configuration's UTC offset), the smallest over
  // the last 64 frames: the network's latency plus the error of the clock mapping. Absent before a frame.
  std::optional<double> clock_offset_ms;
};

class Hl2ssSource final : public sensors::Source {
 public:
  explicit Hl2ssSource(Hl2ssSourceOptions options);
  ~Hl2ssSource() override;

  std::vector<sensors::StreamInfo> streams() const override;
  std::vector<Hl2ssStreamStatus> statuses() const;
  // Blocks until `done` holds for the statuses (checked at every change of them) or timeout_s passes; false on
  // timeout. For callers that wait on the device (the capture, tests), never on a pace.
  bool waitForStatuses(const std::function<bool(const std::vector<Hl2ssStreamStatus>&)>& done, double timeout_s) const;
  std::vector<sensors::DeviceStatus> deviceStatuses() const override;
  // From the device once its calibration came: holo_from_tof (the AHAT extrinsics' inverse) and the map.
  std::optional<geometry::Rigid3> holoFromTof() const;
  std::optional<std::uint64_t> utcOffsetTicks() const;

 protected:
  void run(std::stop_token stop) override;

 private:
  struct Channel;
  struct StatusChange;
  std::int64_t now() const;
  std::vector<Hl2ssStreamStatus> statusesLocked() const;  // under mutex_
  void configure();
  void open(Channel& channel);
  void receive(Channel& channel, std::stop_token stop);
  void handleAhat(Channel& channel, const StreamPacket& packet);
  void setStatus(Channel& channel, const std::string& status, const std::string& reason);
  void waitBackoff(Channel& channel, std::stop_token stop);
  void runVoice(std::stop_token stop);
  void pollVoice(net::TcpStream& connection, std::stop_token stop);
  void publishVoice(const VoiceResult& result);

  Hl2ssSourceOptions options_;
  std::unique_ptr<Channel> ahat_, voice_;
  mutable std::mutex mutex_;  // statuses, calibration
  mutable std::condition_variable changed_;  // notified when a status or the calibration changes
  std::optional<std::uint64_t> utc_offset_ticks_;
  std::shared_ptr<const sensors::UnprojectionMap> ahat_map_;
  std::optional<geometry::Rigid3> holo_from_tof_;
  std::int64_t steady_minus_unix_ns_ = 0;  // host steady clock minus Unix time, at configuration
};

}  // namespace hipnav::devices::hl2ss
