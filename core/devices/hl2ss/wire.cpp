// hl2ss requests, packets and poses (layouts: docs/notes/hl2ss-protocol.md, jdibenes/hl2ss 9a70fad2).
#include "devices/hl2ss/wire.h"

#include <Eigen/Core>
#include <chrono>
#include <cmath>

#include "base/error.h"
#include "devices/hl2ss/bytes.h"

namespace hipnav::devices::hl2ss {

std::uint16_t portNumber(Port port, std::uint16_t port_base) {
  return static_cast<std::uint16_t>(static_cast<int>(port) - kDefaultPortBase + port_base);
}

std::string profileName(VideoProfile profile) {
  switch (profile) {
    case VideoProfile::h264_base: return "H.264 base";
    case VideoProfile::h264_main: return "H.264 main";
    case VideoProfile::h264_high: return "H.264 high";
    case VideoProfile::h265_main: return "H.265 main";
    case VideoProfile::raw: return "raw";
  }
  return "unknown";
}

bool isH26x(VideoProfile profile) { return profile != VideoProfile::raw; }

namespace {

void putOptions(ByteWriter& w, const std::vector<EncoderOption>& options) {
  if (options.size() > 255) throw InvalidInput("hl2ss request: at most 255 encoder options");
  w.u8(static_cast<std::uint8_t>(options.size()));
  for (const EncoderOption& o : options) {
    w.u64(o.key);
    w.u64(o.value);
  }
}

std::vector<EncoderOption> readOptions(ByteReader& r) {
  const std::uint8_t n = r.u8("option count");
  std::vector<EncoderOption> options(n);
  for (EncoderOption& o : options) {
    o.key = r.u64("option key");
    o.value = r.u64("option value");
  }
  return options;
}

StreamMode readMode(ByteReader& r) {
  const std::uint8_t mode = r.u8("mode") & 3;
  if (mode > 2) throw InvalidInput("hl2ss request: mode: 3 is not a stream mode (0 data, 1 data and pose, 2 calibration)");
  return static_cast<StreamMode>(mode);
}

VideoProfile readProfile(ByteReader& r, const char* field) {
  const std::uint8_t p = r.u8(field);
  if (p > 3 && p != 0xFF) throw InvalidInput(std::string("hl2ss request: ") + field + ": " + std::to_string(p) + " is not a profile (0-3, 255 raw)");
  return static_cast<VideoProfile>(p);
}

void checkNonZero(std::uint32_t v, const char* field) {
  if (v == 0) throw InvalidInput(std::string("hl2ss request: ") + field + ": 0 (the server refuses it)");
}

void expectEnd(const ByteReader& r, const char* what) {
  if (r.remaining() != 0)
    throw InvalidInput(std::string(what) + ": " + std::to_string(r.remaining()) + " bytes after the request's end");
}

// The video encoding that ends every stream request: profile u8, level u8, bitrate u32, the options.
void putEncoding(ByteWriter& w, VideoProfile profile, std::uint8_t level, std::uint32_t bitrate, const std::vector<EncoderOption>& options) {
  w.u8(static_cast<std::uint8_t>(profile));
  w.u8(level);
  w.u32(bitrate);
  putOptions(w, options);
}

void readEncoding(ByteReader& r, const char* profile_field, VideoProfile& profile, std::uint8_t& level, std::uint32_t& bitrate,
                  std::vector<EncoderOption>& options) {
  profile = readProfile(r, profile_field);
  level = r.u8("level");
  bitrate = r.u32("bitrate");
  checkNonZero(bitrate, "bitrate");
  options = readOptions(r);
}

// The size of a request whose option count is at `count_offset`.
std::size_t requestSize(std::span<const std::uint8_t> available, std::size_t count_offset) {
  if (available.size() <= count_offset) return 0;
  if ((available[0] & 3) == static_cast<int>(StreamMode::calibration)) return 1;
  return count_offset + 1 + 16 * static_cast<std::size_t>(available[count_offset]);
}

}  // namespace

std::vector<std::uint8_t> encodeRequest(const AhatRequest& r) {
  ByteWriter w;
  w.u8(static_cast<std::uint8_t>(r.mode));
  w.u8(r.divisor);
  w.u8(static_cast<std::uint8_t>(r.profile_z));
  putEncoding(w, r.profile_ab, r.level, r.bitrate, r.options);
  return std::move(w.data());
}

std::vector<std::uint8_t> encodeRequest(const VlcRequest& r) {
  ByteWriter w;
  w.u8(static_cast<std::uint8_t>(r.mode));
  w.u8(r.divisor);
  putEncoding(w, r.profile, r.level, r.bitrate, r.options);
  return std::move(w.data());
}

std::vector<std::uint8_t> encodeRequest(const PvRequest& r) {
  ByteWriter w;
  w.u8(static_cast<std::uint8_t>(r.mode));
  w.u16(r.width);
  w.u16(r.height);
  w.u8(r.framerate);
  w.u8(r.divisor);
  putEncoding(w, r.profile, r.level, r.bitrate, r.options);
  return std::move(w.data());
}

AhatRequest decodeAhatRequest(std::span<const std::uint8_t> bytes) {
  ByteReader r(bytes, "hl2ss AHAT request");
  AhatRequest q;
  q.mode = readMode(r);
  q.divisor = r.u8("divisor");
  checkNonZero(q.divisor, "divisor");
  const std::uint8_t z = r.u8("profile_z");
  if (z > 1) throw InvalidInput("hl2ss AHAT request: profile_z: " + std::to_string(z) + " is not a depth profile (0 same, 1 Zdepth)");
  q.profile_z = static_cast<DepthProfile>(z);
  readEncoding(r, "profile_ab", q.profile_ab, q.level, q.bitrate, q.options);
  expectEnd(r, "hl2ss AHAT request");
  return q;
}

VlcRequest decodeVlcRequest(std::span<const std::uint8_t> bytes) {
  ByteReader r(bytes, "hl2ss VLC request");
  VlcRequest q;
  q.mode = readMode(r);
  q.divisor = r.u8("divisor");
  checkNonZero(q.divisor, "divisor");
  readEncoding(r, "profile", q.profile, q.level, q.bitrate, q.options);
  expectEnd(r, "hl2ss VLC request");
  return q;
}

PvRequest decodePvRequest(std::span<const std::uint8_t> bytes) {
  ByteReader r(bytes, "hl2ss PV request");
  PvRequest q;
  q.mode = readMode(r);
  q.width = r.u16("width");
  q.height = r.u16("height");
  q.framerate = r.u8("framerate");
  if (q.width == 0 || q.height == 0 || q.framerate == 0) throw InvalidInput("hl2ss PV request: width, height and framerate must be positive");
  q.divisor = r.u8("divisor");
  checkNonZero(q.divisor, "divisor");
  readEncoding(r, "profile", q.profile, q.level, q.bitrate, q.options);
  expectEnd(r, "hl2ss PV request");
  return q;
}

std::size_t ahatRequestSize(std::span<const std::uint8_t> available) { return requestSize(available, 9); }
std::size_t vlcRequestSize(std::span<const std::uint8_t> available) { return requestSize(available, 8); }
std::size_t pvRequestSize(std::span<const std::uint8_t> available) {
  if (!available.empty() && (available[0] & 3) == static_cast<int>(StreamMode::calibration)) return 6;  // + w, h, fps
  return requestSize(available, 13);
}

std::vector<std::uint8_t> calibrationRequest() { return {static_cast<std::uint8_t>(StreamMode::calibration)}; }

std::vector<std::uint8_t> pvCalibrationRequest(std::uint16_t width, std::uint16_t height, std::uint8_t framerate) {
  ByteWriter w;
  w.u8(static_cast<std::uint8_t>(StreamMode::calibration));
  w.u16(width);
  w.u16(height);
  w.u8(framerate);
  return std::move(w.data());
}

std::vector<std::uint8_t> encodePacket(const StreamPacket& packet) {
  if (packet.payload.size() > kMaxPayloadBytes) throw InvalidInput("hl2ss packet: payload over " + std::to_string(kMaxPayloadBytes) + " bytes");
  ByteWriter w;
  w.u64(packet.timestamp_ticks);
  w.u32(static_cast<std::uint32_t>(packet.payload.size()));
  w.bytes(packet.payload);
  if (packet.pose)
    for (float v : *packet.pose) w.f32(v);
  return std::move(w.data());
}

PacketAssembler::PacketAssembler(bool with_pose, std::string stream_name) : with_pose_(with_pose), name_(std::move(stream_name)) {}

void PacketAssembler::append(std::span<const std::uint8_t> bytes) {
  if (read_ > 0 && read_ == buffer_.size()) buffer_.clear(), read_ = 0;
  if (read_ > (1u << 20)) {  // drop what was consumed, now and then
    buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(read_));
    read_ = 0;
  }
  buffer_.insert(buffer_.end(), bytes.begin(), bytes.end());
}

std::optional<StreamPacket> PacketAssembler::next() {
  const std::span<const std::uint8_t> rest(buffer_.data() + read_, buffer_.size() - read_);
  if (rest.size() < kPacketHeaderBytes) return std::nullopt;
  ByteReader header(rest, "hl2ss " + name_ + " packet");
  StreamPacket p;
  p.timestamp_ticks = header.u64("timestamp");
  const std::uint32_t size = header.u32("payload size");
  if (size > kMaxPayloadBytes)
    throw InvalidInput("hl2ss " + name_ + " packet: payload size " + std::to_string(size) + " bytes, over the " +
                       std::to_string(kMaxPayloadBytes) + " any stream sends (the stream is out of step)");
  const std::size_t total = kPacketHeaderBytes + size + (with_pose_ ? kPoseBytes : 0);
  if (rest.size() < total) return std::nullopt;
  const auto payload = header.bytes(size, "payload");
  p.payload.assign(payload.begin(), payload.end());
  if (with_pose_) {
    std::array<float, 16> pose{};
    for (float& v : pose) v = header.f32("pose");
    p.pose = pose;
  }
  read_ += total;
  return p;
}

std::optional<geometry::Rigid3> worldFromRig(const std::array<float, 16>& m) {
  for (float v : m)
    if (!std::isfinite(v)) throw InvalidInput("hl2ss pose: not finite");
  if (m[15] == 0) return std::nullopt;  // the server's mark: not located
  // Row-vector convention: p_world = p_rig * M, so M's upper 3x3 is R^T and its last row the translation (m).
  Eigen::Matrix3d r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r(i, j) = m[static_cast<std::size_t>(j * 4 + i)];
  if (!((r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-3) || !(r.determinant() > 0) ||
      std::abs(m[3]) + std::abs(m[7]) + std::abs(m[11]) > 1e-6 || std::abs(m[15] - 1) > 1e-6)
    throw InvalidInput("hl2ss pose: not a rigid transform");
  const Eigen::Vector3d t(m[12], m[13], m[14]);
  return geometry::Rigid3(Eigen::Quaterniond(r).normalized(), 1000.0 * t);
}

std::array<float, 16> encodePose(const geometry::Rigid3& world_from_rig) {
  const Eigen::Matrix3d r = world_from_rig.rotationMatrix();
  const Eigen::Vector3d t = world_from_rig.translation() / 1000.0;
  std::array<float, 16> m{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m[static_cast<std::size_t>(j * 4 + i)] = static_cast<float>(r(i, j));
  for (int i = 0; i < 3; ++i) m[static_cast<std::size_t>(12 + i)] = static_cast<float>(t(i));
  m[15] = 1;
  return m;
}

namespace {
constexpr std::uint64_t kUnixEpochInFiletime = 116444736000000000ULL;  // 1970-01-01 in 100 ns since 1601
}

std::uint64_t filetimeNow() {
  const auto unix_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
  return static_cast<std::uint64_t>(unix_ns / 100) + kUnixEpochInFiletime;
}

std::int64_t unixNanosecondsOfTicks(std::uint64_t ticks, std::uint64_t utc_offset_ticks) {
  const std::uint64_t filetime = ticks + utc_offset_ticks;
  if (filetime < ticks || filetime < kUnixEpochInFiletime || filetime - kUnixEpochInFiletime > 9'000'000'000'000'000'000ULL / 100)
    throw InvalidInput("hl2ss time: " + std::to_string(ticks) + " ticks with the UTC offset " + std::to_string(utc_offset_ticks) +
                       " is not between 1970 and 2255 (a wrong offset)");
  return static_cast<std::int64_t>(filetime - kUnixEpochInFiletime) * 100;
}

}  // namespace hipnav::devices::hl2ss
