// Little-endian bytes by hand for the hl2ss tests, independently of the code under test's ByteWriter.
#pragma once

#include <cstdint>
#include <cstring>
#include <vector>

namespace hipnav::devices::hl2ss::test {

using Bytes = std::vector<std::uint8_t>;

inline void le(Bytes& b, std::uint64_t v, int n) {
  for (int i = 0; i < n; ++i) b.push_back(static_cast<std::uint8_t>((v >> (8 * i)) & 0xFF));
}
inline void f32(Bytes& b, float v) {
  std::uint32_t bits;
  std::memcpy(&bits, &v, 4);
  le(b, bits, 4);
}

}  // namespace hipnav::devices::hl2ss::test
