// The hl2ss wire formats against bytes written out by hand from the documented layouts (docs/notes/hl2ss-protocol.md,
// jdibenes/hl2ss 9a70fad2), not by our encoders: requests, packets in arbitrary pieces, poses, AHAT payloads and
// calibration, and bad input refused with the field named.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "base/error.h"
#include "core/devices/hl2ss_test_bytes.h"
#include "devices/hl2ss/ahat.h"
#include "devices/hl2ss/wire.h"

namespace hipnav::devices::hl2ss {
namespace {

using ::testing::HasSubstr;
using test::Bytes;
using test::f32;
using test::le;

std::string errorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const InvalidInput& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Hl2ssWire, RequestsAreTheDocumentedBytes) {
  // AHAT: mode 1, divisor 1, profile_z same, profile_ab raw, level 255, bitrate 0x01020304, one option (7, 9).
  AhatRequest ahat;
  ahat.bitrate = 0x01020304;
  ahat.options = {{7, 9}};
  Bytes expected = {0x01, 0x01, 0x00, 0xFF, 0xFF, 0x04, 0x03, 0x02, 0x01, 0x01};
  le(expected, 7, 8);
  le(expected, 9, 8);
  EXPECT_EQ(encodeRequest(ahat), expected);
  EXPECT_EQ(decodeAhatRequest(expected), ahat);
  EXPECT_EQ(ahatRequestSize(std::span(expected).first(9)), 0u) << "the option count is byte 9";
  EXPECT_EQ(ahatRequestSize(std::span(expected).first(10)), 26u);
  // VLC: 9 bytes without options; PV: 14, width and height u16 after the mode.
  VlcRequest vlc;
  vlc.mode = StreamMode::data;
  vlc.profile = VideoProfile::h264_high;
  vlc.bitrate = 5;
  EXPECT_EQ(encodeRequest(vlc), (Bytes{0x00, 0x01, 0x02, 0xFF, 0x05, 0x00, 0x00, 0x00, 0x00}));
  PvRequest pv;
  pv.width = 1920;
  pv.height = 1080;
  pv.framerate = 30;
  pv.bitrate = 1;
  EXPECT_EQ(encodeRequest(pv), (Bytes{0x01, 0x80, 0x07, 0x38, 0x04, 30, 0x01, 0xFF, 0xFF, 0x01, 0x00, 0x00, 0x00, 0x00}));
  EXPECT_EQ(decodePvRequest(encodeRequest(pv)), pv);
  EXPECT_EQ(pvCalibrationRequest(1920, 1080, 30), (Bytes{0x02, 0x80, 0x07, 0x38, 0x04, 30}));
  EXPECT_EQ(pvRequestSize(Bytes{0x02}), 6u);
  EXPECT_EQ(calibrationRequest(), Bytes{0x02});
  EXPECT_EQ(portNumber(Port::ahat), 3804);
  EXPECT_EQ(portNumber(Port::ahat, 13800), 13804);
}

TEST(Hl2ssWire, BadRequestsNameTheField) {
  EXPECT_THAT(errorOf([] { decodeAhatRequest(Bytes{0x01, 0x00, 0x00, 0xFF, 0xFF, 1, 0, 0, 0, 0}); }), HasSubstr("divisor: 0"));
  EXPECT_THAT(errorOf([] { decodeAhatRequest(Bytes{0x01, 0x01, 0x00, 0xFF, 0xFF, 0, 0, 0, 0, 0}); }), HasSubstr("bitrate: 0"));
  EXPECT_THAT(errorOf([] { decodeAhatRequest(Bytes{0x01, 0x01, 0x02, 0xFF, 0xFF, 1, 0, 0, 0, 0}); }), HasSubstr("profile_z"));
  EXPECT_THAT(errorOf([] { decodeVlcRequest(Bytes{0x01, 0x01, 0x07, 0xFF, 1, 0, 0, 0, 0}); }), HasSubstr("profile: 7"));
  EXPECT_THAT(errorOf([] { decodeAhatRequest(Bytes{0x01, 0x01, 0x00, 0xFF, 0xFF, 1, 0, 0, 0, 1}); }), HasSubstr("option key"));
  EXPECT_THAT(errorOf([] { decodeVlcRequest(Bytes{0x01, 0x01, 0xFF, 0xFF, 1, 0, 0, 0, 0, 0}); }), HasSubstr("1 bytes after"));
  EXPECT_THAT(errorOf([] { decodePvRequest(Bytes{0x01, 0, 0}); }), HasSubstr("height"));
}

TEST(Hl2ssWire, PacketsAssembleFromAnyPieces) {
  // Three packets with poses: timestamp u64, size u32, payload, 16 f32.
  Bytes stream;
  std::vector<Bytes> payloads = {{1, 2, 3}, {}, Bytes(5000, 0xAB)};
  for (std::size_t i = 0; i < payloads.size(); ++i) {
    le(stream, 1000 + i, 8);
    le(stream, payloads[i].size(), 4);
    stream.insert(stream.end(), payloads[i].begin(), payloads[i].end());
    for (int k = 0; k < 16; ++k) f32(stream, static_cast<float>(k + i));
  }
  std::mt19937 rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    PacketAssembler a(true, "test");
    std::vector<StreamPacket> got;
    for (std::size_t at = 0; at < stream.size();) {
      const std::size_t n = std::min<std::size_t>(stream.size() - at, 1 + rng() % 700);
      a.append(std::span(stream).subspan(at, n));
      at += n;
      while (auto p = a.next()) got.push_back(std::move(*p));
    }
    ASSERT_EQ(got.size(), 3u);
    for (std::size_t i = 0; i < 3; ++i) {
      EXPECT_EQ(got[i].timestamp_ticks, 1000 + i);
      EXPECT_EQ(got[i].payload, payloads[i]);
      ASSERT_TRUE(got[i].pose);
      EXPECT_EQ((*got[i].pose)[15], static_cast<float>(15 + i));
    }
    EXPECT_EQ(a.buffered(), 0u);
  }
  // A header announcing 4 GB is refused before anything is allocated.
  Bytes huge;
  le(huge, 1, 8);
  le(huge, 0xFFFFFFF0u, 4);
  PacketAssembler a(false, "ahat");
  a.append(huge);
  EXPECT_THAT(errorOf([&] { a.next(); }), HasSubstr("payload size 4294967280"));
}

TEST(Hl2ssWire, PosesAreRowVectorMetresToOursInMillimetres) {
  // A quarter turn about z (x to y) and a translation of (0.1, -0.2, 0.3) m, as a row-vector float4x4:
  // p_world = p_rig * M, so M's rows are the images of the axes: x -> (0, 1, 0), y -> (-1, 0, 0).
  const std::array<float, 16> m = {0, 1, 0, 0, -1, 0, 0, 0, 0, 0, 1, 0, 0.1f, -0.2f, 0.3f, 1};
  const auto pose = worldFromRig(m);
  ASSERT_TRUE(pose);
  const Eigen::Vector3d p = *pose * Eigen::Vector3d(10, 0, 0);  // 10 mm along the rig's x
  EXPECT_NEAR(p.x(), 100, 1e-4);
  EXPECT_NEAR(p.y(), -200 + 10, 1e-4);
  EXPECT_NEAR(p.z(), 300, 1e-4);
  const std::array<float, 16> back = encodePose(*pose);
  for (int i = 0; i < 16; ++i) EXPECT_NEAR(back[static_cast<std::size_t>(i)], m[static_cast<std::size_t>(i)], 1e-6) << i;
  EXPECT_FALSE(worldFromRig({})) << "all zeros: not located";
  std::array<float, 16> nan = m;
  nan[5] = NAN;
  EXPECT_THAT(errorOf([&] { worldFromRig(nan); }), HasSubstr("not finite"));
  std::array<float, 16> sheared = m;
  sheared[1] = 0.5f;
  EXPECT_THAT(errorOf([&] { worldFromRig(sheared); }), HasSubstr("not a rigid transform"));
}

TEST(Hl2ssWire, TicksBecomeUnixTimeThroughTheUtcOffset) {
  // 2026-12-24 00:00:00 UTC is 1798070400 s after 1970; in FILETIME 100 ns since 1601.
  const std::uint64_t filetime = 116444736000000000ULL + 1798070400ULL * 10000000ULL;
  EXPECT_EQ(unixNanosecondsOfTicks(12345, filetime - 12345), 1798070400LL * 1000000000LL);
  EXPECT_THAT(errorOf([] { unixNanosecondsOfTicks(1, 5); }), HasSubstr("a wrong offset"));
}

// An AHAT raw payload by hand: size_z 0, size_ab 1 MiB, depth then AB (u16, row-major), sensor ticks.
Bytes ahatPayload(std::uint16_t depth_at_1_2, std::uint16_t ab_at_3_4, std::uint64_t ticks) {
  Bytes b;
  le(b, 0, 4);
  le(b, 2 * 2 * kAhatPixels, 4);
  for (int image = 0; image < 2; ++image)
    for (int row = 0; row < kAhatHeight; ++row)
      for (int col = 0; col < kAhatWidth; ++col) {
        std::uint16_t v = 0;
        if (image == 0 && row == 1 && col == 2) v = depth_at_1_2;
        if (image == 1 && row == 3 && col == 4) v = ab_at_3_4;
        le(b, v, 2);
      }
  le(b, ticks, 8);
  return b;
}

TEST(Hl2ssAhat, RawPayloadsDecodeAndTheServersEncodingMatches) {
  const Bytes payload = ahatPayload(612, 40000, 0x1122334455667788ULL);
  const AhatFrame f = decodeAhatRawPayload(payload);
  EXPECT_EQ(f.depth_mm.at(1, 2), 612);
  EXPECT_EQ(f.depth_mm.at(2, 1), 0);
  EXPECT_EQ(f.active_brightness.at(3, 4), 40000);
  EXPECT_EQ(f.sensor_ticks, 0x1122334455667788ULL);
  EXPECT_EQ(encodeAhatRawPayload(f), payload);
  // The server zeroes depth at and beyond 4090 (its invalid marks).
  AhatFrame far = f;
  far.depth_mm.at(1, 2) = 4090;
  EXPECT_EQ(decodeAhatRawPayload(encodeAhatRawPayload(far)).depth_mm.at(1, 2), 0);
}

TEST(Hl2ssAhat, BadPayloadsNameTheField) {
  Bytes p = ahatPayload(1, 1, 1);
  Bytes truncated(p.begin(), p.end() - 3);
  EXPECT_THAT(errorOf([&] { decodeAhatRawPayload(truncated); }), HasSubstr("bytes, 1048592 expected"));
  Bytes zdepth = p;
  zdepth[0] = 10;
  EXPECT_THAT(errorOf([&] { decodeAhatRawPayload(zdepth); }), HasSubstr("size_z: 10 bytes of Zdepth"));
  Bytes h26x = p;
  h26x[6] = 0;  // size_ab 0x00000000 + ... : not the raw size
  EXPECT_THAT(errorOf([&] { decodeAhatRawPayload(h26x); }), HasSubstr("size_ab"));
  EXPECT_THAT(errorOf([] { decodeAhatRawPayload(Bytes{1, 2}); }), HasSubstr("size_z: 4 bytes at offset 0, only 2 left"));
}

TEST(Hl2ssAhat, TheCalibrationReplyIsItsFloatsInOrder) {
  Bytes b;
  for (std::size_t i = 0; i < kAhatPixels; ++i) f32(b, 0.001f * static_cast<float>(i % 512) - 0.25f);  // uv2x
  for (std::size_t i = 0; i < kAhatPixels; ++i) f32(b, 0.001f * static_cast<float>(i / 512) - 0.25f);  // uv2y
  // Extrinsics rig to camera: a half turn about x and 5 cm along y (row-vector float4x4).
  for (float v : {1.f, 0.f, 0.f, 0.f, 0.f, -1.f, 0.f, 0.f, 0.f, 0.f, -1.f, 0.f, 0.f, 0.05f, 0.f, 1.f}) f32(b, v);
  f32(b, 1000);
  f32(b, 1055);
  for (std::size_t i = 0; i < 2 * kAhatPixels; ++i) f32(b, 1.5f);  // mapx, mapy
  for (float v : {217.f, 217.5f, 256.f, 255.f}) f32(b, v);
  const AhatCalibration c = decodeAhatCalibration(b);
  EXPECT_FLOAT_EQ(c.uv2x[513], 0.001f - 0.25f);
  EXPECT_FLOAT_EQ(c.uv2y[513], 0.001f - 0.25f);
  EXPECT_FLOAT_EQ(c.alias, 1055);
  EXPECT_FLOAT_EQ(c.intrinsics[1], 217.5f);
  const Eigen::Vector3d y = cameraFromRig(c) * Eigen::Vector3d(0, 10, 0);
  EXPECT_NEAR(y.y(), -10 + 50, 1e-4);
  EXPECT_EQ(encodeAhatCalibration(c), b);
  Bytes short_reply(b.begin(), b.end() - 4);
  EXPECT_THAT(errorOf([&] { decodeAhatCalibration(short_reply); }), HasSubstr("4194388 bytes, 4194392 expected"));
  Bytes bad_scale = b;
  const std::size_t scale_at = 4 * (2 * kAhatPixels + 16);
  std::memset(bad_scale.data() + scale_at, 0, 4);
  EXPECT_THAT(errorOf([&] { decodeAhatCalibration(bad_scale); }), HasSubstr("scale and alias"));
}

// The map the simulator gives its AHAT (a pinhole, depth along the ray, the valid circle snapped to a pixel) goes
// through the calibration reply and comes back the same map: the same rays, the same valid pixels, the same
// circle. A point is then its depth away from the sensor along its ray.
TEST(Hl2ssAhat, AMapSurvivesTheCalibrationReply) {
  const sensors::PinholeIntrinsics k{kAhatWidth, kAhatHeight, 220, 220, 255.5, 255.5, {}};
  sensors::UnprojectionMap map = sensors::pinholeUnprojectionMap(k, 0.48 * 512);
  map.depth_along_ray = true;
  map.valid_radius_px = sensors::farthestPixelWithin(kAhatWidth, kAhatHeight, map.valid_radius_px);
  const geometry::Rigid3 camera_from_rig = geometry::Rigid3::fromAxisAngle(Eigen::Vector3d(0.1, -0.2, 0.05), Eigen::Vector3d(3, -12, 6));
  const AhatCalibration sent = ahatCalibrationOf(map, camera_from_rig);
  const AhatCalibration got = decodeAhatCalibration(encodeAhatCalibration(sent));
  const sensors::UnprojectionMap back = ahatUnprojection(got);
  EXPECT_EQ(back.valid_radius_px, map.valid_radius_px);
  EXPECT_EQ(back.valid_centre_col, map.valid_centre_col);
  for (int row = 0; row < kAhatHeight; row += 7)
    for (int col = 0; col < kAhatWidth; col += 5) {
      ASSERT_EQ(back.isValidPixel(row, col), map.isValidPixel(row, col)) << row << ", " << col;
      if (map.isValidPixel(row, col)) ASSERT_EQ(back.u.at(row, col), map.u.at(row, col));
    }
  EXPECT_TRUE(back.depth_along_ray);
  EXPECT_NEAR(got.intrinsics[0], 220, 1e-3);
  EXPECT_NEAR(got.intrinsics[2], 255.5, 1e-3);
  EXPECT_NEAR(geometry::translationDistance(cameraFromRig(got), camera_from_rig), 0, 1e-3);
  EXPECT_NEAR(back.point(40, 300, 612).norm(), 612, 1e-3) << "depth along the ray";
  EXPECT_LT(back.point(40, 300, 612).z(), 612 - 50);
  // No ray at the centre: refused.
  AhatCalibration blind = got;
  std::fill(blind.uv2x.begin(), blind.uv2x.end(), 0.f);
  std::fill(blind.uv2y.begin(), blind.uv2y.end(), 0.f);
  EXPECT_THAT(errorOf([&] { ahatUnprojection(blind); }), HasSubstr("no ray at the image centre"));
}

}  // namespace
}  // namespace hipnav::devices::hl2ss
