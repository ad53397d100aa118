// Fuzz target for the streaming receive path: OpenIGTLink bytes through the checked reader (the server's limits
// and the headset's), in chunks as a socket would deliver them, then command and state parsing; the same bytes
// as a UDP datagram. libFuzzer cannot make a mutated body match its CRC-64, so the bytes are read twice: as given
// (the CRC and header checks) and with every message's CRC recomputed (the body decoders).
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "streaming/command.h"
#include "streaming/datagram.h"
#include "streaming/igtl_codec.h"
#include "streaming/update.h"

namespace {

void readAll(const std::uint8_t* data, std::size_t size, hipnav::streaming::ReaderLimits limits, std::size_t chunk) {
  using namespace hipnav::streaming;
  MessageReader reader(limits);
  for (std::size_t at = 0; at < size; at += chunk) {
    reader.feed(data + at, std::min(chunk, size - at));
    for (;;) {
      const ReadResult r = reader.next();
      if (r.status == ReadStatus::need_more) break;
      if (r.status == ReadStatus::fatal) return;
      if (r.status == ReadStatus::message && r.message.text) {
        parseCommand(*r.message.text);
        parseStateJson(*r.message.text);
      }
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace hipnav::streaming;
  // The last byte picks the chunk size (1..256) the socket "delivers".
  const std::size_t chunk = size > 0 ? static_cast<std::size_t>(data[size - 1]) + 1 : 1;
  readAll(data, size, ReaderLimits{.max_body_bytes = 4096, .max_string_bytes = 800}, chunk);
  readAll(data, size, ReaderLimits{.max_body_bytes = 1 << 20, .max_string_bytes = 1 << 16, .decode_meshes = true}, size > 0 ? size : 1);
  std::vector<std::uint8_t> sealed(data, data + size);
  if (refreshCrcs(sealed.data(), sealed.size()) > 0) {
    readAll(sealed.data(), sealed.size(), ReaderLimits{.max_body_bytes = 4096, .max_string_bytes = 800}, chunk);
    readAll(sealed.data(), sealed.size(),
            ReaderLimits{.max_body_bytes = 1 << 20, .max_string_bytes = 1 << 16, .decode_meshes = true}, sealed.size());
  }
  decodeDatagram(data, size);
  parseCommand(std::string(reinterpret_cast<const char*>(data), size));
  return 0;
}
