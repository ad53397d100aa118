// The UDP datagram for light headset apps: one per guidance update, fixed layout, little-endian, versioned
// (layout with byte offsets in docs/streaming.md).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

#include "streaming/update.h"

namespace hipnav::streaming {

constexpr std::uint32_t kDatagramMagic = 0x5641'4e48;  // "HNAV" as bytes 'H' 'N' 'A' 'V'
constexpr std::uint16_t kDatagramVersion = 1;
constexpr std::size_t kDatagramBytes = 124;

using Datagram = std::array<std::uint8_t, kDatagramBytes>;

Datagram encodeDatagram(const StreamUpdate& update);

struct DecodedDatagram {
  std::optional<StreamUpdate> update;  // poses, states, errors, stage, sequence, timestamp (no stage name or reason)
  std::string error;                   // why it was refused
};
// Refuses (with the reason) a wrong size, magic, version or checksum. Never throws.
DecodedDatagram decodeDatagram(const std::uint8_t* data, std::size_t size);

// CRC-32 (IEEE 802.3, the zlib one) of the bytes.
std::uint32_t crc32(const std::uint8_t* data, std::size_t size);

}  // namespace hipnav::streaming
