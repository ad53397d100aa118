// Fuzz target for the hl2ss wire decoders (core/devices/hl2ss): the first byte picks one (modulo 13), the rest is its input.
// Stream requests (the emulator's side), the packet assembler fed in pieces, poses, AHAT and VLC raw payloads and
// calibration replies; each must refuse with InvalidInput or decode, never crash or read out of bounds.
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>

#include "base/error.h"
#include "devices/hl2ss/ahat.h"
#include "devices/hl2ss/vlc.h"
#include "devices/hl2ss/voice.h"
#include "devices/hl2ss/wire.h"

namespace hl2ss = hipnav::devices::hl2ss;

namespace {
void assemble(std::span<const std::uint8_t> in, bool with_pose) {
  hl2ss::PacketAssembler a(with_pose, "fuzz");
  const std::size_t piece = in.empty() ? 1 : 1 + in[0] % 97;
  for (std::size_t at = 0; at < in.size(); at += piece) {
    a.append(in.subspan(at, std::min(piece, in.size() - at)));
    while (auto p = a.next())
      if (p->pose) (void)hl2ss::worldFromRig(*p->pose);
  }
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::span<const std::uint8_t> in(data + 1, size - 1);
  try {
    switch (data[0] % 13) {
      case 0: (void)hl2ss::decodeAhatRequest(in), (void)hl2ss::ahatRequestSize(in); break;
      case 1: (void)hl2ss::decodeVlcRequest(in), (void)hl2ss::vlcRequestSize(in); break;
      case 2: (void)hl2ss::decodePvRequest(in), (void)hl2ss::pvRequestSize(in); break;
      case 3: assemble(in, true); break;
      case 4: assemble(in, false); break;
      case 5: {
        std::array<float, 16> m{};
        std::memcpy(m.data(), in.data(), std::min(in.size(), sizeof m));
        (void)hl2ss::worldFromRig(m);
        break;
      }
      case 6: (void)hl2ss::decodeAhatRawPayload(in); break;
      case 7: (void)hl2ss::decodeAhatCalibration(in); break;
      case 8: (void)hl2ss::decodeVlcRawPayload(in); break;
      case 9: (void)hl2ss::decodeVlcCalibration(in); break;
      case 10: (void)hl2ss::voiceRegistrationSize(in), (void)hl2ss::decodeVoiceRegistration(in); break;
      case 11: (void)hl2ss::decodeVoiceResult(in.first(std::min<std::size_t>(in.size(), hl2ss::kVoiceResultBytes))); break;
      case 12: {
        const std::string text(in.begin(), in.end());
        std::u16string units(in.size() / 2, u'\0');
        std::memcpy(units.data(), in.data(), units.size() * 2);
        try {
          (void)hl2ss::utf16OfUtf8(text);
        } catch (const hipnav::Error&) {
        }
        (void)hl2ss::utf8OfUtf16(units);
        break;
      }
    }
  } catch (const hipnav::Error&) {
  }
  return 0;
}
