// H.264/H.265 of the hl2ss streams through libavcodec (video_codec.h), and the AHAT's picture layout (ahat.h):
// encoded by libx264/libx265 as the emulator does, decoded as the client does, compared with the pictures sent.
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>

#include "base/error.h"
#include "devices/hl2ss/ahat.h"
#include "devices/hl2ss/video_codec.h"

namespace hipnav::devices::hl2ss {
namespace {

// A scene with edges that moves: a gradient, a bright disc sliding right, fine stripes.
Yuv420Image testPicture(int width, int height, int frame) {
  Yuv420Image p = makeYuv420(width, height);
  for (int row = 0; row < height; ++row)
    for (int col = 0; col < width; ++col) {
      const double dx = col - (width / 4.0 + 3.0 * frame), dy = row - height / 2.0;
      double value = 40 + 120.0 * col / width + ((row / 8) % 2 ? 10 : 0);
      if (dx * dx + dy * dy < 30.0 * 30.0) value = 230;
      p.y[static_cast<std::size_t>(row) * width + col] = static_cast<std::uint8_t>(value);
    }
  for (std::size_t i = 0; i < p.u.size(); ++i) {
    p.u[i] = static_cast<std::uint8_t>(100 + i % 50);
    p.v[i] = static_cast<std::uint8_t>(150 - i % 40);
  }
  return p;
}

double psnr(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b) {
  double sum = 0;
  for (std::size_t i = 0; i < a.size(); ++i) sum += (a[i] - b[i]) * static_cast<double>(a[i] - b[i]);
  const double mse = sum / static_cast<double>(a.size());
  return mse == 0 ? 99 : 10 * std::log10(255.0 * 255.0 / mse);
}

class CodecRoundTrip : public ::testing::TestWithParam<VideoProfile> {};

TEST_P(CodecRoundTrip, EachUnitDecodesToItsPictureInTheSameCall) {
  VideoEncoderOptions o;
  o.profile = GetParam();
  o.width = 320;
  o.height = 240;
  VideoEncoder encoder(o);
  VideoDecoder decoder(o.profile);
  for (int frame = 0; frame < 12; ++frame) {
    const Yuv420Image sent = testPicture(o.width, o.height, frame);
    const std::vector<std::uint8_t> unit = encoder.encode(sent);
    if (frame == 0 && o.profile != VideoProfile::h265_main) {  // led by its access-unit delimiter, as the server's
      ASSERT_GE(unit.size(), 6u);
      EXPECT_EQ(std::vector<std::uint8_t>(unit.begin(), unit.begin() + 5), (std::vector<std::uint8_t>{0, 0, 0, 1, 9}));
    }
    const std::optional<Yuv420Image> got = decoder.decode(unit);
    ASSERT_TRUE(got) << "frame " << frame << " came out late";
    ASSERT_EQ(got->width, o.width);
    ASSERT_EQ(got->height, o.height);
    EXPECT_GT(psnr(sent.y, got->y), 34.0) << "frame " << frame;
    EXPECT_GT(psnr(sent.u, got->u), 34.0) << "frame " << frame;
  }
}

INSTANTIATE_TEST_SUITE_P(Profiles, CodecRoundTrip,
                         ::testing::Values(VideoProfile::h264_base, VideoProfile::h264_main, VideoProfile::h264_high, VideoProfile::h265_main),
                         [](const auto& p) { return std::string(p.param == VideoProfile::h265_main ? "H265" : "H264_") +
                                                       std::to_string(static_cast<int>(p.param)); });

TEST(VideoDecoder, AStreamJoinedAfterItsKeyFrameShowsNothingUntilTheNext) {
  VideoEncoderOptions o;
  o.width = 160;
  o.height = 128;
  o.gop = 5;
  VideoEncoder encoder(o);
  VideoDecoder decoder(o.profile);
  for (int frame = 0; frame < 10; ++frame) {
    const std::vector<std::uint8_t> unit = encoder.encode(testPicture(o.width, o.height, frame));
    if (frame == 0) continue;  // the key frame lost: what follows refers to it
    const std::optional<Yuv420Image> got = decoder.decode(unit);
    if (frame < 5) EXPECT_FALSE(got) << "frame " << frame << " shown without its key frame";
    else EXPECT_TRUE(got) << "frame " << frame << " (after the next key frame) not shown";
  }
}

TEST(VideoDecoder, GarbageAndTruncatedUnitsAreRefusedNeverShown) {
  VideoEncoderOptions o;
  o.width = 160;
  o.height = 128;
  VideoEncoder encoder(o);
  const std::vector<std::uint8_t> key = encoder.encode(testPicture(o.width, o.height, 0));
  VideoDecoder decoder(o.profile);
  std::vector<std::uint8_t> garbage(500);
  std::iota(garbage.begin(), garbage.end(), std::uint8_t{7});
  try {
    EXPECT_FALSE(decoder.decode(garbage));
  } catch (const InvalidInput&) {
  }
  EXPECT_THROW(decoder.decode({}), InvalidInput);
  VideoDecoder fresh(o.profile);
  const std::vector<std::uint8_t> half(key.begin(), key.begin() + static_cast<std::ptrdiff_t>(key.size() / 2));
  try {
    EXPECT_FALSE(fresh.decode(half)) << "half a key frame was shown as a picture";
  } catch (const InvalidInput&) {
  }
  EXPECT_TRUE(fresh.decode(key)) << "the decoder did not recover on a whole key frame";
}

TEST(VideoCodec, RawHasNoCodecAndSizesMustBeEven) {
  EXPECT_THROW(VideoDecoder(VideoProfile::raw), InvalidInput);
  VideoEncoderOptions o;
  o.profile = VideoProfile::raw;
  o.width = o.height = 64;
  EXPECT_THROW(VideoEncoder{o}, InvalidInput);
  o.profile = VideoProfile::h264_main;
  o.width = 63;
  EXPECT_THROW(VideoEncoder{o}, InvalidInput);
}

TEST(VideoCodec, Nv12AndI420AreTheSamePicture) {
  const Yuv420Image p = testPicture(64, 32, 1);
  const std::vector<std::uint8_t> nv12 = nv12FromYuv420(p);
  ASSERT_EQ(nv12.size(), 64u * 32 * 3 / 2);
  EXPECT_EQ(nv12[64 * 32], p.u[0]);
  EXPECT_EQ(nv12[64 * 32 + 1], p.v[0]);
  EXPECT_EQ(nv12[64 * 32 + 7], p.v[3]);
  const Yuv420Image back = yuv420FromNv12(nv12, 64, 32);
  EXPECT_EQ(back.y, p.y);
  EXPECT_EQ(back.u, p.u);
  EXPECT_EQ(back.v, p.v);
  EXPECT_THROW(yuv420FromNv12(std::span(nv12).first(100), 64, 32), InvalidInput);
}

AhatFrame ahatTestFrame() {
  AhatFrame f;
  f.depth_mm = sensors::ImageU16(kAhatWidth, kAhatHeight);
  f.active_brightness = sensors::ImageU16(kAhatWidth, kAhatHeight);
  for (std::size_t i = 0; i < kAhatPixels; ++i) {
    f.depth_mm.data[i] = static_cast<std::uint16_t>(300 + i % 700);
    f.active_brightness.data[i] = static_cast<std::uint16_t>((i * 37) % 60000);
  }
  f.sensor_ticks = 123456789;
  return f;
}

TEST(AhatPicture, DepthInFourMillimetreStepsBrightnessAtHalfWidthAsSquares) {
  AhatFrame f = ahatTestFrame();
  f.depth_mm.data[0] = 4090;  // invalid: sent as 0
  f.depth_mm.data[1] = 1023;
  f.active_brightness.data[0] = 10000;   // sqrt 100: arrives exact
  f.active_brightness.data[1] = 1;       // an odd pixel: replaced by its even neighbour's
  f.active_brightness.data[2] = 65535;   // sqrt 255.998: 255, arrives as 65025
  f.active_brightness.data[4] = 99;      // sqrt 9.95: 9, arrives as 81
  const AhatFrame got = ahatFrameOfPicture(ahatPictureOf(f), f.sensor_ticks);
  EXPECT_EQ(got.depth_mm.data[0], 0);
  EXPECT_EQ(got.depth_mm.data[1], 1020);
  EXPECT_EQ(got.active_brightness.data[0], 10000);
  EXPECT_EQ(got.active_brightness.data[1], 10000);
  EXPECT_EQ(got.active_brightness.data[2], 65025);
  EXPECT_EQ(got.active_brightness.data[3], 65025);
  EXPECT_EQ(got.active_brightness.data[4], 81);
  EXPECT_EQ(got.active_brightness.data[5], 81);
  for (std::size_t i = 2; i < kAhatPixels; ++i)
    ASSERT_EQ(got.depth_mm.data[i], f.depth_mm.data[i] / 4 * 4) << "pixel " << i;
  EXPECT_EQ(got.sensor_ticks, f.sensor_ticks);
}

TEST(AhatPicture, ThroughH264AtTheClientsDefaultBitrateDepthStaysWithinAFewSteps) {
  const AhatFrame f = ahatTestFrame();
  VideoEncoderOptions o;
  o.profile = VideoProfile::h264_main;
  o.width = kAhatWidth;
  o.height = kAhatHeight;
  o.framerate = 45;
  o.bitrate = static_cast<std::int64_t>(kAhatWidth * kAhatHeight * 45 * 12 / 75.0 * 16);  // AHAT "same": x16
  VideoEncoder encoder(o);
  VideoDecoder decoder(o.profile);
  const std::vector<std::uint8_t> payload = encodeAhatCodedPayload(encoder.encode(ahatPictureOf(f)), f.sensor_ticks);
  const AhatCodedPayload coded = splitAhatCodedPayload(payload);
  EXPECT_EQ(coded.sensor_ticks, f.sensor_ticks);
  const std::optional<Yuv420Image> picture = decoder.decode(coded.access_unit);
  ASSERT_TRUE(picture);
  const AhatFrame got = ahatFrameOfPicture(*picture, coded.sensor_ticks);
  double sum = 0;
  for (std::size_t i = 0; i < kAhatPixels; ++i) sum += std::abs(got.depth_mm.data[i] - f.depth_mm.data[i] / 4 * 4);
  EXPECT_LT(sum / kAhatPixels, 4.0) << "mean depth error (mm) beyond the quantisation";
}

TEST(AhatPicture, CodedPayloadFieldsAreChecked) {
  const std::vector<std::uint8_t> unit = {0, 0, 0, 1, 9, 16};
  std::vector<std::uint8_t> payload = encodeAhatCodedPayload(unit, 5);
  EXPECT_EQ(splitAhatCodedPayload(payload).access_unit.size(), unit.size());
  payload[0] = 1;  // size_z: Zdepth is not this profile
  EXPECT_THROW(splitAhatCodedPayload(payload), InvalidInput);
  payload[0] = 0;
  payload.pop_back();
  EXPECT_THROW(splitAhatCodedPayload(payload), InvalidInput);
  EXPECT_THROW(splitAhatCodedPayload(encodeAhatCodedPayload({}, 5)), InvalidInput);
}

}  // namespace
}  // namespace hipnav::devices::hl2ss
