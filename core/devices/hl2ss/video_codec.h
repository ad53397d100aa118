// H.264 and H.265 for the hl2ss streams, through FFmpeg's libavcodec (FFmpeg stays inside video_codec.cpp).
// The headset's server encodes each frame into one access unit (Media Foundation, no B-frames); the client decodes
// each unit into one frame at once. The encoder here stands in for the headset's in the emulator: libx264 or
// libx265, zero latency, a key frame every `gop` frames, the H.264 units led by an access-unit delimiter as the
// server's are (hl2ss 9a70fad2 viewer/hl2ss.py:979-1001 strips it).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "devices/hl2ss/wire.h"

namespace hipnav::devices::hl2ss {

// A decoded picture in planar 4:2:0 (I420): width x height luma, (width / 2) x (height / 2) for each chroma plane,
// rows without padding.
struct Yuv420Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> y, u, v;
};
Yuv420Image makeYuv420(int width, int height);  // even sizes; luma 0, chroma 128
// The NV12 layout the server hands its encoder (interleaved chroma) from and to I420.
Yuv420Image yuv420FromNv12(std::span<const std::uint8_t> nv12, int width, int height);
std::vector<std::uint8_t> nv12FromYuv420(const Yuv420Image& image);

class VideoDecoder {
 public:
  explicit VideoDecoder(VideoProfile profile);  // an H.26x profile; throws InvalidInput for raw
  ~VideoDecoder();
  VideoDecoder(const VideoDecoder&) = delete;
  VideoDecoder& operator=(const VideoDecoder&) = delete;

  // One access unit in, its picture out. nullopt while the decoder has no picture to show (no key frame yet: a
  // stream joined mid-GOP) or when the picture is damaged (concealed by the decoder: never shown). Throws
  // InvalidInput with libavcodec's reason when a unit after the first picture cannot be decoded at all.
  std::optional<Yuv420Image> decode(std::span<const std::uint8_t> access_unit);

 private:
  struct State;
  std::unique_ptr<State> state_;
};

struct VideoEncoderOptions {
  VideoProfile profile = VideoProfile::h264_main;
  int width = 0, height = 0;   // even
  int framerate = 30;
  std::int64_t bitrate = 0;    // bits/s; 0: the hl2ss client's default for the profile (w h fps 12 / 75, HEVC / 150)
  int gop = 0;                 // frames between key frames; 0: one second
};

class VideoEncoder {
 public:
  explicit VideoEncoder(const VideoEncoderOptions& options);  // throws InvalidInput for raw or a bad size
  ~VideoEncoder();
  VideoEncoder(const VideoEncoder&) = delete;
  VideoEncoder& operator=(const VideoEncoder&) = delete;

  // One picture in, its access unit out (zero latency: never held back).
  std::vector<std::uint8_t> encode(const Yuv420Image& image);

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace hipnav::devices::hl2ss
