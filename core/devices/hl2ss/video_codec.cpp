// libavcodec behind video_codec.h. FFmpeg 5.1 (Debian 12): send_packet/receive_frame, whole access units, so no
// parser and no delimiter trick is needed on our side.
#include "devices/hl2ss/video_codec.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavutil/error.h>
#include <libavutil/frame.h>
#include <libavutil/log.h>
#include <libavutil/opt.h>
}

#include <cstring>
#include <mutex>
#include <string>

#include "base/error.h"

namespace hipnav::devices::hl2ss {
namespace {

std::string averror(int code) {
  char text[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(code, text, sizeof text);
  return text;
}

// libavcodec's own messages would interleave with ours on stderr; its errors come back to us as codes anyway.
void quietLibav() {
  static std::once_flag once;
  std::call_once(once, [] { av_log_set_level(AV_LOG_FATAL); });
}

bool isHevc(VideoProfile profile) { return profile == VideoProfile::h265_main; }

void requireH26x(VideoProfile profile, const char* who) {
  if (!isH26x(profile)) throw InvalidInput(std::string(who) + ": the raw profile has no video codec");
}

void copyPlane(const std::uint8_t* from, int stride, int width, int height, std::vector<std::uint8_t>& to) {
  to.resize(static_cast<std::size_t>(width) * height);
  for (int row = 0; row < height; ++row)
    std::memcpy(to.data() + static_cast<std::size_t>(row) * width, from + static_cast<std::ptrdiff_t>(row) * stride, width);
}

struct FrameDeleter {
  void operator()(AVFrame* f) const { av_frame_free(&f); }
};
struct PacketDeleter {
  void operator()(AVPacket* p) const { av_packet_free(&p); }
};
struct ContextDeleter {
  void operator()(AVCodecContext* c) const { avcodec_free_context(&c); }
};

}  // namespace

Yuv420Image makeYuv420(int width, int height) {
  if (width <= 0 || height <= 0 || width % 2 || height % 2)
    throw InvalidInput("video: a 4:2:0 picture needs even, positive sizes (" + std::to_string(width) + " x " + std::to_string(height) + ")");
  Yuv420Image image;
  image.width = width;
  image.height = height;
  image.y.assign(static_cast<std::size_t>(width) * height, 0);
  image.u.assign(image.y.size() / 4, 128);
  image.v.assign(image.y.size() / 4, 128);
  return image;
}

Yuv420Image yuv420FromNv12(std::span<const std::uint8_t> nv12, int width, int height) {
  Yuv420Image image = makeYuv420(width, height);
  if (nv12.size() != image.y.size() * 3 / 2)
    throw InvalidInput("video: an NV12 picture of " + std::to_string(width) + " x " + std::to_string(height) + " has " +
                       std::to_string(image.y.size() * 3 / 2) + " bytes, not " + std::to_string(nv12.size()));
  std::memcpy(image.y.data(), nv12.data(), image.y.size());
  const std::uint8_t* uv = nv12.data() + image.y.size();
  for (std::size_t i = 0; i < image.u.size(); ++i) {
    image.u[i] = uv[2 * i];
    image.v[i] = uv[2 * i + 1];
  }
  return image;
}

std::vector<std::uint8_t> nv12FromYuv420(const Yuv420Image& image) {
  std::vector<std::uint8_t> nv12(image.y.size() * 3 / 2);
  std::memcpy(nv12.data(), image.y.data(), image.y.size());
  std::uint8_t* uv = nv12.data() + image.y.size();
  for (std::size_t i = 0; i < image.u.size(); ++i) {
    uv[2 * i] = image.u[i];
    uv[2 * i + 1] = image.v[i];
  }
  return nv12;
}

struct VideoDecoder::State {
  std::unique_ptr<AVCodecContext, ContextDeleter> context;
  std::unique_ptr<AVPacket, PacketDeleter> packet{av_packet_alloc()};
  std::unique_ptr<AVFrame, FrameDeleter> frame{av_frame_alloc()};
  std::vector<std::uint8_t> padded;  // libavcodec reads up to AV_INPUT_BUFFER_PADDING_SIZE bytes past the unit
  bool shown = false;                // a picture came out: the stream has had its key frame
};

VideoDecoder::VideoDecoder(VideoProfile profile) : state_(std::make_unique<State>()) {
  requireH26x(profile, "video decoder");
  quietLibav();
  const AVCodec* codec = avcodec_find_decoder(isHevc(profile) ? AV_CODEC_ID_HEVC : AV_CODEC_ID_H264);
  if (!codec) throw Error("video decoder: libavcodec has no " + profileName(profile) + " decoder");
  state_->context.reset(avcodec_alloc_context3(codec));
  // One thread and low delay: each unit's picture comes out of the call that decodes it (frame threads hold it).
  state_->context->thread_count = 1;
  state_->context->flags |= AV_CODEC_FLAG_LOW_DELAY;
  if (const int rc = avcodec_open2(state_->context.get(), codec, nullptr); rc < 0)
    throw Error("video decoder: cannot open libavcodec's " + profileName(profile) + " decoder: " + averror(rc));
  if (!state_->packet || !state_->frame) throw Error("video decoder: out of memory");
}

VideoDecoder::~VideoDecoder() = default;

std::optional<Yuv420Image> VideoDecoder::decode(std::span<const std::uint8_t> unit) {
  if (unit.empty()) throw InvalidInput("video decoder: an empty access unit");
  State& s = *state_;
  s.padded.assign(unit.begin(), unit.end());
  s.padded.resize(unit.size() + AV_INPUT_BUFFER_PADDING_SIZE, 0);
  s.packet->data = s.padded.data();
  s.packet->size = static_cast<int>(unit.size());
  const int sent = avcodec_send_packet(s.context.get(), s.packet.get());
  // Before its first key frame a stream's units refer to parameter sets the decoder has not had: nothing to show.
  if (sent == AVERROR_INVALIDDATA && !s.shown) return std::nullopt;
  if (sent < 0 && sent != AVERROR(EAGAIN)) throw InvalidInput("video decoder: the access unit cannot be decoded: " + averror(sent));
  const int received = avcodec_receive_frame(s.context.get(), s.frame.get());
  if (received == AVERROR(EAGAIN)) return std::nullopt;
  if (received < 0) throw InvalidInput("video decoder: no picture from the access unit: " + averror(received));
  const AVFrame& f = *s.frame;
  const bool damaged = (f.flags & AV_FRAME_FLAG_CORRUPT) || f.decode_error_flags != 0;
  if (damaged || (f.format != AV_PIX_FMT_YUV420P && f.format != AV_PIX_FMT_YUVJ420P)) {
    av_frame_unref(s.frame.get());
    if (damaged) return std::nullopt;
    throw InvalidInput("video decoder: the stream is not 8-bit 4:2:0 (libavcodec pixel format " + std::to_string(f.format) + ")");
  }
  Yuv420Image image;
  image.width = f.width;
  image.height = f.height;
  copyPlane(f.data[0], f.linesize[0], f.width, f.height, image.y);
  copyPlane(f.data[1], f.linesize[1], f.width / 2, f.height / 2, image.u);
  copyPlane(f.data[2], f.linesize[2], f.width / 2, f.height / 2, image.v);
  av_frame_unref(s.frame.get());
  s.shown = true;
  return image;
}

struct VideoEncoder::State {
  std::unique_ptr<AVCodecContext, ContextDeleter> context;
  std::unique_ptr<AVPacket, PacketDeleter> packet{av_packet_alloc()};
  std::unique_ptr<AVFrame, FrameDeleter> frame{av_frame_alloc()};
  std::int64_t next_pts = 0;
};

namespace {
const char* x264ProfileOf(VideoProfile p) {
  return p == VideoProfile::h264_base ? "baseline" : p == VideoProfile::h264_main ? "main" : "high";
}
}  // namespace

VideoEncoder::VideoEncoder(const VideoEncoderOptions& o) : state_(std::make_unique<State>()) {
  requireH26x(o.profile, "video encoder");
  (void)makeYuv420(o.width, o.height);  // checks the size
  quietLibav();
  const bool hevc = isHevc(o.profile);
  const AVCodec* codec = avcodec_find_encoder_by_name(hevc ? "libx265" : "libx264");
  if (!codec) throw Error(std::string("video encoder: libavcodec was built without ") + (hevc ? "libx265" : "libx264"));
  state_->context.reset(avcodec_alloc_context3(codec));
  AVCodecContext& c = *state_->context;
  c.width = o.width;
  c.height = o.height;
  c.pix_fmt = AV_PIX_FMT_YUV420P;
  c.time_base = {1, o.framerate};
  c.framerate = {o.framerate, 1};
  const double factor = hevc ? 1.0 / 150 : 1.0 / 75;  // the hl2ss client's default bitrates (lnm:11-31)
  c.bit_rate = o.bitrate > 0 ? o.bitrate : static_cast<std::int64_t>(o.width * o.height * o.framerate * 12 * factor);
  c.gop_size = o.gop > 0 ? o.gop : o.framerate;
  c.max_b_frames = 0;
  c.thread_count = 1;
  av_opt_set(c.priv_data, "preset", "ultrafast", 0);
  av_opt_set(c.priv_data, "tune", "zerolatency", 0);
  if (hevc) {
    av_opt_set(c.priv_data, "x265-params", "log-level=none", 0);
  } else {
    av_opt_set(c.priv_data, "profile", x264ProfileOf(o.profile), 0);
    av_opt_set_int(c.priv_data, "aud", 1, 0);  // each unit led by its delimiter, as the headset's are
  }
  if (const int rc = avcodec_open2(&c, codec, nullptr); rc < 0)
    throw Error("video encoder: cannot open " + std::string(codec->name) + ": " + averror(rc));
  AVFrame& f = *state_->frame;
  f.format = AV_PIX_FMT_YUV420P;
  f.width = o.width;
  f.height = o.height;
  if (const int rc = av_frame_get_buffer(&f, 0); rc < 0) throw Error("video encoder: " + averror(rc));
}

VideoEncoder::~VideoEncoder() = default;

std::vector<std::uint8_t> VideoEncoder::encode(const Yuv420Image& image) {
  State& s = *state_;
  AVFrame& f = *s.frame;
  if (image.width != f.width || image.height != f.height || image.y.size() != static_cast<std::size_t>(f.width) * f.height ||
      image.u.size() != image.y.size() / 4 || image.v.size() != image.y.size() / 4)
    throw InvalidInput("video encoder: the picture is not " + std::to_string(f.width) + " x " + std::to_string(f.height) + " 4:2:0");
  if (const int rc = av_frame_make_writable(&f); rc < 0) throw Error("video encoder: " + averror(rc));
  const auto fill = [](const std::vector<std::uint8_t>& plane, int width, int height, std::uint8_t* to, int stride) {
    for (int row = 0; row < height; ++row)
      std::memcpy(to + static_cast<std::ptrdiff_t>(row) * stride, plane.data() + static_cast<std::size_t>(row) * width, width);
  };
  fill(image.y, f.width, f.height, f.data[0], f.linesize[0]);
  fill(image.u, f.width / 2, f.height / 2, f.data[1], f.linesize[1]);
  fill(image.v, f.width / 2, f.height / 2, f.data[2], f.linesize[2]);
  f.pts = s.next_pts++;
  if (const int rc = avcodec_send_frame(s.context.get(), &f); rc < 0) throw Error("video encoder: " + averror(rc));
  std::vector<std::uint8_t> unit;
  for (;;) {
    const int rc = avcodec_receive_packet(s.context.get(), s.packet.get());
    if (rc == AVERROR(EAGAIN) || rc == AVERROR_EOF) break;
    if (rc < 0) throw Error("video encoder: " + averror(rc));
    unit.insert(unit.end(), s.packet->data, s.packet->data + s.packet->size);
    av_packet_unref(s.packet.get());
  }
  if (unit.empty()) throw Error("video encoder: the encoder held the picture back (zero latency expected)");
  return unit;
}

}  // namespace hipnav::devices::hl2ss
