// A HoloLens 2 running hl2ss as a Source: the AHAT depth and active brightness as our ToF frames ("tof"), the front
// VLC pair turned upright as our IR stereo frames ("stereo_ir"), each frame's rig-to-world pose as the headset's
// pose ("headset", anchor_from_holo: hl2ss's world is our anchor, its rig our holo frame), with the device's
// calibration and clock, and the wearer's spoken commands ("voice"). Each stream runs on its own thread and
// reconnects by itself with backoff; one silent for stall_s is `lost` at once (statuses() judges the age when asked,
// on the options' clock) and reopened.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "base/tcp.h"
#include "devices/hl2ss/ahat.h"
#include "devices/hl2ss/pv.h"
#include "devices/hl2ss/vlc.h"
#include "devices/hl2ss/voice.h"
#include "devices/hl2ss/wire.h"
#include "sensors/source.h"

namespace hipnav::devices::hl2ss {

struct Hl2ssSourceOptions {
  std::string host = "127.0.0.1";
  std::uint16_t port_base = kDefaultPortBase;
  std::map<Port, std::uint16_t> ports;  // overrides of port_base's (an emulator on ports the system chose)
  bool ahat = true;   // the AHAT: ToF frames
  bool vlc = false;   // the front VLC pair: IR stereo frames
  bool pv = false;    // the PV colour camera: colour frames "pv" (needs ahat or vlc: their poses place it on the rig)
  // Each stream's profile: raw, or H.264/H.265 decoded by libavcodec (the AHAT's depth then in 4 mm steps and its
  // active brightness at half width: ahat.h), at the hl2ss client's default bitrates.
  VideoProfile ahat_profile = VideoProfile::raw, vlc_profile = VideoProfile::raw, pv_profile = VideoProfile::raw;
  std::uint16_t pv_width = 960, pv_height = 540;
  std::uint8_t pv_framerate = 30;
  // A left and a right frame further apart than this are not a pair (the front pair is exposed together; a frame
  // whose partner was lost waits for none).
  double vlc_pair_tolerance_s = 0.004;
  double stall_s = 0.2;                 // a stream without a packet this long (or longer) is lost
  double connect_timeout_s = 1.0;
  double first_backoff_s = 0.1, max_backoff_s = 2.0;  // between reconnection attempts, doubling
  // Voice input (port 3815): the workflow's phrases registered, what is recognised published on "voice" as the
  // command events the window and the recordings take; results less sure than max_voice_confidence (0 high, 1
  // medium, 2 low) are dropped.
  bool voice = true;
  double voice_poll_s = 0.1;
  std::uint32_t max_voice_confidence = 1;
  // The workstation's steady clock (ns) that stamps arrivals and judges stalls and backoffs; tests step their own.
  std::function<std::int64_t()> clock_ns;
};

// "hl2ss:HOST[:PORT_BASE][/SENSORS]" (the sources' command-line spelling), SENSORS a comma-separated list of ahat,
// vlc and pv (default ahat), each with an optional profile after a colon: raw (default), h264 (main), h264-base,
// h264-high or h265, e.g. hl2ss:192.168.1.7/ahat:h264,pv:h265; throws InvalidInput naming what is wrong.
bool isHl2ssSpec(const std::string& spec);
Hl2ssSourceOptions parseHl2ssSpec(const std::string& spec);
constexpr const char* kHl2ssSpecForm = "hl2ss:HOST[:PORT_BASE][/ahat,vlc,pv[:PROFILE]]";
// The profile names of the spelling above; throws InvalidInput for another.
VideoProfile videoProfileNamed(const std::string& name);

// The rig as the headset gives it: each streamed sensor's pose in the rig's frame (our holo), mm.
struct Hl2ssRig {
  std::optional<geometry::Rigid3> holo_from_tof;          // the AHAT extrinsics' inverse
  std::optional<geometry::Rigid3> holo_from_stereo_left;  // the left-front VLC camera's, upright
  std::optional<geometry::Rigid3> right_from_left;        // the front pair's, upright
  // The PV camera's: the mean over its first frames of the rig's pose (interpolated to the frame's time) to the
  // frame's own pose, both from the headset's tracker. The device's placement of it, which a lab refines
  // (calibrate pv).
  std::optional<geometry::Rigid3> holo_from_pv;
};
// As the fields of a rig calibration file (docs/navigation.md): JSON text.
std::string rigCalibrationJson(const Hl2ssRig& rig);

// What the headset says of itself before any frame: the clock's offset and the calibration of each sensor asked for.
struct Hl2ssDeviceInfo {
  std::uint64_t utc_offset_ticks = 0;
  std::optional<AhatCalibration> ahat;
  std::optional<VlcUprightCamera> vlc_left, vlc_right;
  Hl2ssRig rig;
};
// Asks the headset (the remote configuration, then each sensor's calibration); throws net::NetworkError when it does
// not answer in time, InvalidInput when a calibration is malformed.
Hl2ssDeviceInfo fetchHl2ssDeviceInfo(const Hl2ssSourceOptions& options);

// One hl2ss stream as the workstation sees it.
struct Hl2ssStreamStatus {
  std::string name;          // "ahat", "vlc left-front", "vlc right-front", "pv", "voice"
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
  // The same for the rig as far as the device has given it (the PV's placement comes with its first frames).
  bool waitForRig(const std::function<bool(const Hl2ssRig&)>& done, double timeout_s) const;
  std::vector<sensors::DeviceStatus> deviceStatuses() const override;
  // From the device once each calibration came (the fields of the sensors not yet calibrated are absent).
  Hl2ssRig rig() const;
  std::optional<geometry::Rigid3> holoFromTof() const { return rig().holo_from_tof; }
  std::optional<std::uint64_t> utcOffsetTicks() const;
  std::uint64_t unpairedVlcFrames() const;  // a left or right frame dropped without its partner

 protected:
  void run(std::stop_token stop) override;

 private:
  struct Channel;
  struct StatusChange;
  struct VlcHalf;  // one camera's frame waiting for its partner
  struct FramePose {
    std::optional<geometry::Rigid3> world_from_rig;
    std::string status;  // ok, not_located, bad_frame
  };
  // A frame's pose: none when the headset could not locate itself (all zeros), never the last one reused.
  static FramePose framePose(const StreamPacket& packet);
  std::int64_t now() const;
  std::int64_t stallNs() const;  // a stream silent this long (or longer) is lost
  std::vector<Hl2ssStreamStatus> statusesLocked() const;  // under mutex_
  std::vector<Channel*> sensorChannels() const;
  void runStream(Channel& channel, std::stop_token stop);
  void configureClock();
  void calibrate(Channel& channel);
  void open(Channel& channel);
  void receive(Channel& channel, std::stop_token stop);
  sensors::FrameHeader noteFrame(Channel& channel, std::uint64_t timestamp_ticks, const FramePose& pose);
  void handleAhat(Channel& channel, const StreamPacket& packet);
  void handleVlc(Channel& channel, const StreamPacket& packet);
  void handlePv(Channel& channel, const StreamPacket& packet);
  void noteRigPose(std::uint64_t ticks, const FramePose& pose);
  void placePv(std::uint64_t ticks, const geometry::Rigid3& world_from_pv);
  void pairVlc(std::size_t side, VlcHalf half);
  void setStatus(Channel& channel, const std::string& status, const std::string& reason);
  void waitBackoff(Channel& channel, std::stop_token stop);
  void runVoice(std::stop_token stop);
  void pollVoice(net::TcpStream& connection, std::stop_token stop);
  void publishVoice(const VoiceResult& result);

  Hl2ssSourceOptions options_;
  bool stepped_clock_ = false;  // the options' own clock: the backoff waits for it
  std::unique_ptr<Channel> ahat_, vlc_left_, vlc_right_, pv_, voice_;
  mutable std::mutex mutex_;  // statuses, calibration
  mutable std::condition_variable changed_;  // notified when a status or the calibration changes
  std::mutex clock_mutex_;                   // the first stream to open asks the remote configuration
  std::optional<std::uint64_t> utc_offset_ticks_;
  std::shared_ptr<const sensors::UnprojectionMap> ahat_map_;
  std::array<double, 5> pv_distortion_{};  // the PV calibration's (k1 k2 p1 p2 k3)
  std::shared_ptr<const VlcUprightCamera> vlc_camera_[2];  // left-front, right-front (with their maps: shared, not copied per frame)
  Hl2ssRig rig_;
  std::deque<std::pair<std::uint64_t, geometry::Rigid3>> rig_poses_;  // the last second's located rig poses
  std::vector<geometry::Rigid3> pv_placements_;                       // holo_from_pv of each frame until enough
  std::int64_t steady_minus_unix_ns_ = 0;  // host steady clock minus Unix time, at configuration
  // The front pair: each side's latest frame until its partner comes; published under the lock, in order.
  mutable std::mutex pair_mutex_;
  std::unique_ptr<VlcHalf> pending_[2];
  std::uint64_t pair_sequence_ = 0, unpaired_ = 0;
};

}  // namespace hipnav::devices::hl2ss
