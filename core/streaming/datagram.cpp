// The versioned UDP datagram: encode and checked decode.
#include "streaming/datagram.h"

#include <cmath>
#include <cstring>
#include <Eigen/Geometry>

namespace hipnav::streaming {
namespace {

enum Flag : std::uint8_t {
  kNavigating = 1 << 0,
  kFemur = 1 << 1,
  kDrill = 1 << 2,
  kArrow = 1 << 3,
  kPositionError = 1 << 4,
  kAngleError = 1 << 5,
};
constexpr std::size_t kPoseOffsets[3] = {36, 64, 92};
constexpr std::size_t kCrcOffset = 120;

template <typename T>
void put(Datagram& d, std::size_t offset, T value) {
  std::uint8_t bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  // Little-endian on the wire whatever the host.
  if constexpr (sizeof(T) > 1) {
    std::uint64_t v = 0;
    std::memcpy(&v, &value, sizeof(T));
    for (std::size_t i = 0; i < sizeof(T); ++i) bytes[i] = static_cast<std::uint8_t>(v >> (8 * i));
  }
  std::memcpy(d.data() + offset, bytes, sizeof(T));
}

template <typename T>
T get(const std::uint8_t* p, std::size_t offset) {
  std::uint64_t v = 0;
  for (std::size_t i = 0; i < sizeof(T); ++i) v |= static_cast<std::uint64_t>(p[offset + i]) << (8 * i);
  T value;
  std::memcpy(&value, &v, sizeof(T));
  return value;
}

void putPose(Datagram& d, std::size_t offset, const geometry::Rigid3& pose) {
  const Eigen::Vector3d t = pose.translation();
  const Eigen::Quaterniond q(pose.rotationMatrix());
  const double values[7] = {t.x(), t.y(), t.z(), q.w(), q.x(), q.y(), q.z()};
  for (int i = 0; i < 7; ++i) put(d, offset + 4 * static_cast<std::size_t>(i), static_cast<float>(values[i]));
}

std::optional<geometry::Rigid3> getPose(const std::uint8_t* p, std::size_t offset) {
  double v[7];
  for (int i = 0; i < 7; ++i) {
    v[i] = get<float>(p, offset + 4 * static_cast<std::size_t>(i));
    if (!std::isfinite(v[i])) return std::nullopt;
  }
  Eigen::Quaterniond q(v[3], v[4], v[5], v[6]);
  if (std::abs(q.norm() - 1.0) > 1e-3) return std::nullopt;
  q.normalize();
  return geometry::Rigid3(q, Eigen::Vector3d(v[0], v[1], v[2]));
}

}  // namespace

std::uint32_t crc32(const std::uint8_t* data, std::size_t size) {
  std::uint32_t crc = 0xffffffffu;
  for (std::size_t i = 0; i < size; ++i) {
    crc ^= data[i];
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}

Datagram encodeDatagram(const StreamUpdate& u) {
  Datagram d{};
  put(d, 0, kDatagramMagic);
  put(d, 4, kDatagramVersion);
  put(d, 6, static_cast<std::uint16_t>(kDatagramBytes));
  put(d, 8, u.sequence);
  put(d, 16, static_cast<std::int64_t>(std::llround(u.timestamp_s * 1e9)));
  d[24] = static_cast<std::uint8_t>(u.head);
  d[25] = static_cast<std::uint8_t>(u.shaft);
  d[26] = static_cast<std::uint8_t>(u.stage);
  std::uint8_t flags = u.navigating ? kNavigating : 0;
  const std::optional<geometry::Rigid3>* poses[3] = {&u.anchor_from_femur, &u.anchor_from_drill, &u.anchor_from_arrow};
  const Flag pose_flags[3] = {kFemur, kDrill, kArrow};
  for (int i = 0; i < 3; ++i) {
    if (!poses[i]->has_value()) continue;
    flags |= pose_flags[i];
    putPose(d, kPoseOffsets[i], **poses[i]);
  }
  if (u.position_error_mm) flags |= kPositionError;
  if (u.angle_error_deg) flags |= kAngleError;
  d[27] = flags;
  put(d, 28, static_cast<float>(u.position_error_mm.value_or(0.0)));
  put(d, 32, static_cast<float>(u.angle_error_deg.value_or(0.0)));
  put(d, kCrcOffset, crc32(d.data(), kCrcOffset));
  return d;
}

DecodedDatagram decodeDatagram(const std::uint8_t* p, std::size_t size) {
  DecodedDatagram out;
  if (size < 8) {
    out.error = "datagram of " + std::to_string(size) + " bytes is shorter than its 8-byte preamble";
    return out;
  }
  if (get<std::uint32_t>(p, 0) != kDatagramMagic) {
    out.error = "not a hipnav datagram (magic)";
    return out;
  }
  const auto version = get<std::uint16_t>(p, 4);
  if (version != kDatagramVersion) {
    out.error = "datagram version " + std::to_string(version) + " (this reader knows version 1)";
    return out;
  }
  if (size != kDatagramBytes || get<std::uint16_t>(p, 6) != kDatagramBytes) {
    out.error = "version 1 datagram of " + std::to_string(size) + " bytes (expected 124)";
    return out;
  }
  if (get<std::uint32_t>(p, kCrcOffset) != crc32(p, kCrcOffset)) {
    out.error = "datagram checksum mismatch";
    return out;
  }
  StreamUpdate u;
  u.sequence = get<std::uint64_t>(p, 8);
  u.timestamp_s = static_cast<double>(get<std::int64_t>(p, 16)) * 1e-9;
  if (p[24] > 2 || p[25] > 2 || p[26] > 6) {
    out.error = "datagram state out of range";
    return out;
  }
  u.head = static_cast<ArrowState>(p[24]);
  u.shaft = static_cast<ArrowState>(p[25]);
  u.stage = p[26];
  const std::uint8_t flags = p[27];
  u.navigating = flags & kNavigating;
  std::optional<geometry::Rigid3>* poses[3] = {&u.anchor_from_femur, &u.anchor_from_drill, &u.anchor_from_arrow};
  const Flag pose_flags[3] = {kFemur, kDrill, kArrow};
  for (int i = 0; i < 3; ++i) {
    if (!(flags & pose_flags[i])) continue;
    *poses[i] = getPose(p, kPoseOffsets[i]);
    if (!poses[i]->has_value()) {
      out.error = "datagram pose is not a rigid transform";
      return out;
    }
  }
  if (flags & kPositionError) u.position_error_mm = get<float>(p, 28);
  if (flags & kAngleError) u.angle_error_deg = get<float>(p, 32);
  out.update = u;
  return out;
}

}  // namespace hipnav::streaming
