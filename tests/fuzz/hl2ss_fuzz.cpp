// Fuzz target for the hl2ss wire decoders (core/devices/hl2ss): the first byte picks one (modulo 15), the rest is its input.
// Stream requests (the emulator's side), the packet assembler fed in pieces, poses, AHAT and VLC raw payloads and
// calibration replies, a VLC calibration whose K, extrinsics and maps the input overwrites turned upright and applied
// to an image, PV raw payloads (NV12 and metadata) and PV poses; each must refuse with InvalidInput or decode, never
// crash or read out of bounds.
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>

#include "base/error.h"
#include "devices/hl2ss/ahat.h"
#include "devices/hl2ss/pv.h"
#include "devices/hl2ss/unity_scene.h"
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
// A well-formed VLC calibration reply with its K, extrinsics and the start of mapx overwritten by the input, then
// the camera turned upright and its undistortion applied.
void uprightVlc(std::span<const std::uint8_t> in) {
  static const std::vector<std::uint8_t> reply = hl2ss::encodeVlcCalibration(
      hl2ss::vlcCalibrationOf({480, 640, 450, 450, 239.5, 319.5, {}}, hipnav::geometry::Rigid3(), hl2ss::Port::vlc_left_front));
  std::vector<std::uint8_t> bytes = reply;
  const std::size_t extrinsics = 2 * hl2ss::kVlcPixels * 4, mapx = extrinsics + 64, k = bytes.size() - 16;
  const std::size_t n = in.size();
  std::memcpy(bytes.data() + k, in.data(), std::min<std::size_t>(n, 16));
  if (n > 16) std::memcpy(bytes.data() + extrinsics, in.data() + 16, std::min<std::size_t>(n - 16, 64));
  if (n > 80) std::memcpy(bytes.data() + mapx, in.data() + 80, std::min<std::size_t>(n - 80, 4096));
  const hl2ss::Port port = n % 2 ? hl2ss::Port::vlc_left_front : hl2ss::Port::vlc_right_front;
  const hl2ss::VlcUprightCamera camera = hl2ss::uprightCamera(hl2ss::decodeVlcCalibration(bytes), port);
  (void)hl2ss::uprightImage(hipnav::sensors::ImageU8(hl2ss::kVlcWidth, hl2ss::kVlcHeight, 1, 77), camera);
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::span<const std::uint8_t> in(data + 1, size - 1);
  try {
    switch (data[0] % 20) {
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
      case 13: uprightVlc(in); break;
      case 14: {
        const hl2ss::PvFrame f = hl2ss::decodePvRawPayload(in);
        (void)hl2ss::colorFrameOf(f, {});
        std::array<float, 16> m{};
        std::memcpy(m.data(), in.data(), std::min(in.size(), sizeof m));
        (void)hl2ss::worldFromPv(m);
        break;
      }
      case 15: {  // an AHAT H.264 payload: our split, libavcodec's decoding, our unpacking of the picture
        hl2ss::VideoDecoder decoder(hl2ss::VideoProfile::h264_main);
        const hl2ss::AhatCodedPayload coded = hl2ss::splitAhatCodedPayload(in);
        if (const auto picture = decoder.decode(coded.access_unit)) (void)hl2ss::ahatFrameOfPicture(*picture, coded.sensor_ticks);
        break;
      }
      case 16: {
        hl2ss::VideoDecoder decoder(hl2ss::VideoProfile::h265_main);
        (void)hl2ss::decodeVlcCodedPayload(in, decoder);
        break;
      }
      case 17: {
        hl2ss::VideoDecoder decoder(hl2ss::VideoProfile::h264_high);
        (void)hl2ss::decodePvCodedPayload(in, decoder);
        break;
      }
      case 18: {  // a client's Unity commands, applied to the emulated plugin's scene as its server reads them
        hl2ss::UnityScene scene;
        for (std::size_t used = 0, size = 0; (size = hl2ss::unityCommandSize(in.subspan(used))) != 0 && in.size() - used >= size; used += size)
          (void)scene.apply(hl2ss::decodeUnityCommand(in.subspan(used, size)));
        (void)scene.json(0);
        break;
      }
      case 19: (void)hl2ss::pvDistortionOf(hl2ss::decodePvCalibration(in)); break;  // the PV's mode-2 reply
    }
  } catch (const hipnav::Error&) {
  }
  return 0;
}
