// The hl2ss wire protocol (jdibenes/hl2ss, commit 9a70fad2, May 2025; docs/notes/hl2ss-protocol.md names the files
// and lines each layout was read from): what a client sends to open a stream, and the packets a stream sends back.
// Implemented from that documented behaviour; no hl2ss code is copied or linked. TCP, little-endian throughout.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "geometry/rigid3.h"

namespace hipnav::devices::hl2ss {

// The server's ports (hl2ss/hl2ss/server_ports.h); a port base other than 3800 offsets them all (the emulator).
enum class Port : std::uint16_t {
  vlc_left_front = 3800,
  vlc_left_left = 3801,
  vlc_right_front = 3802,
  vlc_right_right = 3803,
  ahat = 3804,
  long_throw = 3805,
  remote_configuration = 3809,
  pv = 3810,
  voice_input = 3815,
  unity_message_queue = 3816,
};
constexpr std::uint16_t kDefaultPortBase = 3800;
std::uint16_t portNumber(Port port, std::uint16_t port_base = kDefaultPortBase);

// The first byte of a stream's request: its low two bits (the server ignores the rest).
enum class StreamMode : std::uint8_t {
  data = 0,           // frames
  data_with_pose = 1, // frames, each followed by the rig-to-world (PV: camera-to-world) pose
  calibration = 2,    // one reply: the sensor's calibration
};

enum class VideoProfile : std::uint8_t { h264_base = 0, h264_main = 1, h264_high = 2, h265_main = 3, raw = 0xFF };
enum class DepthProfile : std::uint8_t { same = 0, zdepth = 1 };  // AHAT: depth with the AB stream, or Zdepth-compressed
std::string profileName(VideoProfile profile);
bool isH26x(VideoProfile profile);

// Encoder options: (key, value) pairs the server passes to its H.26x encoder.
struct EncoderOption {
  std::uint64_t key = 0, value = 0;
  bool operator==(const EncoderOption&) const = default;
};

// The request that opens a research-mode depth stream (AHAT, port 3804): 10 bytes and 16 per option.
struct AhatRequest {
  StreamMode mode = StreamMode::data_with_pose;
  std::uint8_t divisor = 1;  // every divisor-th frame; the server refuses 0
  DepthProfile profile_z = DepthProfile::same;
  VideoProfile profile_ab = VideoProfile::raw;
  std::uint8_t level = 255;      // H.26x level (255: the encoder's default)
  std::uint32_t bitrate = 1;     // bits/s; the server refuses 0, even for raw
  std::vector<EncoderOption> options;
  bool operator==(const AhatRequest&) const = default;
};

// The request that opens a VLC grey camera stream (ports 3800-3803): 9 bytes and 16 per option.
struct VlcRequest {
  StreamMode mode = StreamMode::data_with_pose;
  std::uint8_t divisor = 1;
  VideoProfile profile = VideoProfile::raw;
  std::uint8_t level = 255;
  std::uint32_t bitrate = 1;
  std::vector<EncoderOption> options;
  bool operator==(const VlcRequest&) const = default;
};

// The request that opens the PV colour stream (port 3810): 14 bytes and 16 per option. The PV subsystem must have
// been started first (startPvSubsystemRequest), or the server closes the connection without a word.
struct PvRequest {
  StreamMode mode = StreamMode::data_with_pose;
  std::uint16_t width = 960, height = 540;
  std::uint8_t framerate = 30;
  std::uint8_t divisor = 1;
  VideoProfile profile = VideoProfile::raw;
  std::uint8_t level = 255;
  std::uint32_t bitrate = 1;
  std::vector<EncoderOption> options;
  bool operator==(const PvRequest&) const = default;
};

std::vector<std::uint8_t> encodeRequest(const AhatRequest& r);
std::vector<std::uint8_t> encodeRequest(const VlcRequest& r);
std::vector<std::uint8_t> encodeRequest(const PvRequest& r);
// The server side (the emulator): a request from its bytes; throws InvalidInput with the field and the reason
// (too short, divisor or bitrate 0, an unknown profile, more bytes than the request has).
AhatRequest decodeAhatRequest(std::span<const std::uint8_t> bytes);
VlcRequest decodeVlcRequest(std::span<const std::uint8_t> bytes);
PvRequest decodePvRequest(std::span<const std::uint8_t> bytes);
// How many bytes a request of this kind needs once its first `available` bytes are in (the option count is in
// them): 0 while it cannot tell yet.
std::size_t ahatRequestSize(std::span<const std::uint8_t> available);
std::size_t vlcRequestSize(std::span<const std::uint8_t> available);
std::size_t pvRequestSize(std::span<const std::uint8_t> available);

// The calibration request: the mode byte alone (PV adds width, height and frame rate).
std::vector<std::uint8_t> calibrationRequest();
std::vector<std::uint8_t> pvCalibrationRequest(std::uint16_t width, std::uint16_t height, std::uint8_t framerate);

// One stream packet: u64 timestamp (100 ns ticks of the headset's QPC clock), u32 payload size, the payload, and in
// mode 1 a 64-byte pose after it, not counted in the size.
struct StreamPacket {
  std::uint64_t timestamp_ticks = 0;
  std::vector<std::uint8_t> payload;
  std::optional<std::array<float, 16>> pose;  // as sent: a WinRT float4x4, row-major, row-vector convention
};
constexpr std::size_t kPacketHeaderBytes = 12;
constexpr std::size_t kPoseBytes = 64;
// Larger payloads are refused before anything is allocated (the largest real one, AHAT raw, is 1 MiB + 16 bytes;
// PV raw at 3904 x 2196 is 12.9 MB).
constexpr std::uint32_t kMaxPayloadBytes = 32u << 20;

std::vector<std::uint8_t> encodePacket(const StreamPacket& packet);

// Splits a TCP byte stream into packets as bytes arrive, in any pieces. A header that announces more than
// kMaxPayloadBytes throws InvalidInput (the stream is then out of step and must be reopened).
class PacketAssembler {
 public:
  explicit PacketAssembler(bool with_pose, std::string stream_name);
  void append(std::span<const std::uint8_t> bytes);
  std::optional<StreamPacket> next();
  std::size_t buffered() const { return buffer_.size() - read_; }

 private:
  bool with_pose_;
  std::string name_;
  std::vector<std::uint8_t> buffer_;
  std::size_t read_ = 0;
};

// The pose of a frame: rig (or PV camera) to world, the matrix's transpose in our column-vector convention, metres
// to millimetres. Nothing when the server marks the pose invalid (all zeros: the headset could not locate itself);
// throws InvalidInput for a pose that is not finite or not a rotation (within 1e-3).
std::optional<geometry::Rigid3> worldFromRig(const std::array<float, 16>& pose);
// The inverse: what the server sends for world_from_rig (mm), float precision.
std::array<float, 16> encodePose(const geometry::Rigid3& world_from_rig);

// Device ticks: 100 ns. Host time (Unix ns) of a tick count given the remote configuration's QPC-to-UTC offset
// (100 ns, FILETIME epoch 1601).
constexpr std::int64_t kTicksPerSecond = 10'000'000;
std::int64_t unixNanosecondsOfTicks(std::uint64_t ticks, std::uint64_t utc_offset_ticks);
// The system clock now as FILETIME (100 ns since 1601): the UTC offset of a device clock that reads 0 now.
std::uint64_t filetimeNow();

}  // namespace hipnav::devices::hl2ss
