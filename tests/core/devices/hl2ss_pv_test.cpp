// The PV colour camera through hl2ss: the raw payload against hand-written NV12 bytes and metadata (BT.601 video
// range: Y 16 is black, 235 white), the row padding to 64 bytes, bad payloads named, the Windows camera pose turned
// into ours, and the subsystem's start request byte for byte.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "base/error.h"
#include "core/devices/hl2ss_test_bytes.h"
#include "devices/hl2ss/pv.h"

namespace hipnav::devices::hl2ss {
namespace {

using ::testing::HasSubstr;
using test::Bytes;
using test::f32;
using test::le;

// 80 bytes of metadata as the server writes them (stream_pv.cpp; viewer/hl2ss.py decode_pv offsets).
void metadata(Bytes& b, float fx, float fy, float cx, float cy, std::uint16_t w, std::uint16_t h) {
  for (float v : {fx, fy, cx, cy}) f32(b, v);
  le(b, 33'333, 8);                       // exposure time
  le(b, 0, 8), le(b, 0, 8);               // exposure compensation
  le(b, 100, 4), le(b, 1, 4), le(b, 400, 4), le(b, 5500, 4);  // lens, focus, ISO, white balance
  f32(b, 1), f32(b, 1);                   // ISO gains
  f32(b, 1), f32(b, 1), f32(b, 1);        // white balance gains
  le(b, w, 2), le(b, h, 2);
}

// A 2 x 2 image whose rows are padded to 64 bytes: Y black, white / two mid greys; chroma neutral.
Bytes tinyPayload() {
  Bytes b;
  const std::uint8_t rows[2][2] = {{16, 235}, {126, 126}};
  for (const auto& row : rows) {
    b.insert(b.end(), row, row + 2);
    b.insert(b.end(), 62, 0);  // padding to the 64-byte stride
  }
  b.push_back(128), b.push_back(128);  // U, V of the one 2 x 2 block
  b.insert(b.end(), 62, 0);
  metadata(b, 760.5f, 761.25f, 0.5f, 0.75f, 2, 2);
  return b;
}

TEST(Hl2ssPv, RawPayloadIsPaddedNv12ThenItsMetadata) {
  EXPECT_EQ(pvStride(960), 960u);
  EXPECT_EQ(pvStride(1000), 1024u);
  EXPECT_EQ(pvStride(2), 64u);
  const PvFrame f = decodePvRawPayload(tinyPayload());
  ASSERT_EQ(f.rgb.width, 2);
  ASSERT_EQ(f.rgb.channels, 3);
  for (int c = 0; c < 3; ++c) {
    EXPECT_LE(f.rgb.at(0, 0, c), 1);    // Y 16: black
    EXPECT_GE(f.rgb.at(0, 1, c), 254);  // Y 235: white
    EXPECT_NEAR(f.rgb.at(1, 0, c), (126 - 16) * 255.0 / 219, 1.5);
  }
  EXPECT_EQ(f.metadata.fx, 760.5f);
  EXPECT_EQ(f.metadata.fy, 761.25f);
  EXPECT_EQ(f.metadata.cy, 0.75f);
  EXPECT_EQ(f.metadata.iso_speed, 400u);
  const sensors::ColorFrame colour = colorFrameOf(f, {3, 100, 200});
  EXPECT_EQ(colour.intrinsics, (sensors::PinholeIntrinsics{2, 2, 760.5, 761.25, 0.5, 0.75, {}}));
  EXPECT_EQ(colour.header.sequence, 3u);
}

// The emulator's encoding decodes to the image within the 4:2:0 chroma's loss on a smooth image.
TEST(Hl2ssPv, TheEmulatorsEncodingDecodesToTheImage) {
  sensors::ImageU8 rgb(96, 54, 3);
  for (int r = 0; r < rgb.height; ++r)
    for (int c = 0; c < rgb.width; ++c) {
      rgb.at(r, c, 0) = static_cast<std::uint8_t>(40 + 2 * c);
      rgb.at(r, c, 1) = static_cast<std::uint8_t>(60 + 3 * r);
      rgb.at(r, c, 2) = static_cast<std::uint8_t>(100 + c / 2 + r);
    }
  PvMetadata m = pvMetadataOf({96, 54, 70, 70, 47.5, 26.5, {}});
  const auto payload = encodePvRawPayload(rgb, m);
  EXPECT_EQ(payload.size(), pvStride(96) * 54 * 3 / 2 + kPvMetadataBytes);  // 128-byte rows
  const PvFrame f = decodePvRawPayload(payload);
  int worst = 0;
  for (std::size_t i = 0; i < rgb.data.size(); ++i) worst = std::max(worst, std::abs(int(rgb.data[i]) - int(f.rgb.data[i])));
  EXPECT_LE(worst, 6);
  EXPECT_EQ(f.metadata.cx, 47.5f);
}

TEST(Hl2ssPv, BadPayloadsNameTheField) {
  auto expectError = [](const Bytes& b, const std::string& what) {
    try {
      decodePvRawPayload(b);
      ADD_FAILURE() << "accepted: " << what;
    } catch (const InvalidInput& e) {
      EXPECT_THAT(e.what(), HasSubstr(what));
    }
  };
  expectError(Bytes(79), "79 bytes, shorter than its 80 bytes of metadata");
  Bytes short_image = tinyPayload();
  short_image.erase(short_image.begin());
  expectError(short_image, "191 bytes of image, 192 expected for raw NV12 at 2 x 2");
  Bytes odd;
  odd.insert(odd.end(), 192, 0);
  metadata(odd, 700, 700, 1, 1, 3, 2);
  expectError(odd, "resolution: 3 x 2 is not an even, non-zero size");
  Bytes no_focal;
  no_focal.insert(no_focal.end(), 192, 0);
  metadata(no_focal, 0, 700, 1, 1, 2, 2);
  expectError(no_focal, "focal length: must be positive and finite");
}

// The mode-2 reply, 52 float32 in PV_Mode2's order; the distortion into ours (k1 k2 p1 p2 k3).
TEST(Hl2ssPv, TheCalibrationIsFiftyTwoFloatsAndGivesTheDistortion) {
  PvCalibration c;
  c.focal_length = {1470.5f, 1469.25f};
  c.principal_point = {955.5f, 510.75f};
  c.radial = {-0.05f, 0.02f, 0.003f};
  c.tangential = {0.001f, -0.0007f};
  c.extrinsics_mf = {0, 0, 0, 0, 0, 0, 1};
  const Bytes bytes = encodePvCalibration(c);
  ASSERT_EQ(bytes.size(), 208u);
  float first[9];
  std::memcpy(first, bytes.data(), sizeof first);  // little-endian, as the host here
  EXPECT_EQ(first[0], 1470.5f);
  EXPECT_EQ(first[3], 510.75f);
  EXPECT_EQ(first[4], -0.05f);  // radial k1 after the principal point
  EXPECT_EQ(first[7], 0.001f);  // then tangential p1
  EXPECT_EQ(decodePvCalibration(bytes), c);
  const auto d = pvDistortionOf(c);
  EXPECT_EQ(d, (std::array<double, 5>{-0.05f, 0.02f, 0.001f, -0.0007f, 0.003f}));
  auto expectError = [](const Bytes& b, const std::string& what) {
    try {
      decodePvCalibration(b);
      ADD_FAILURE() << "accepted: " << what;
    } catch (const InvalidInput& e) {
      EXPECT_THAT(e.what(), HasSubstr(what));
    }
  };
  expectError(Bytes(bytes.begin(), bytes.end() - 4), "204 bytes, 208 expected");
  Bytes nan = bytes;
  const float q = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(nan.data() + 4 * 30, &q, 4);
  expectError(nan, "extrinsics: not finite");
  PvCalibration no_focal = c;
  no_focal.focal_length[1] = 0;
  expectError(encodePvCalibration(no_focal), "focal length");
}

// A PV pose as sent: a Windows camera (+y up, looking along -z) 0.5 m up, turned 90 degrees about the world's y.
// In our convention the camera looks along its +z: the world's +x here (the Windows camera's -z), and its +y (down)
// is the world's -y.
TEST(Hl2ssPv, TheWindowsCamerasPoseBecomesOurs) {
  // Row vectors: rows are the camera's axes in the world, then the position (m).
  const std::array<float, 16> pose = {0, 0, 1, 0,  0, 1, 0, 0,  -1, 0, 0, 0,  0, 0.5f, 0, 1};
  const geometry::Rigid3 world_from_pv = *worldFromPv(pose);
  EXPECT_TRUE(world_from_pv.rotation().toRotationMatrix().col(2).isApprox(Eigen::Vector3d(1, 0, 0)));
  EXPECT_TRUE(world_from_pv.rotation().toRotationMatrix().col(1).isApprox(Eigen::Vector3d(0, -1, 0)));
  EXPECT_TRUE(world_from_pv.translation().isApprox(Eigen::Vector3d(0, 500, 0)));
  EXPECT_FALSE(worldFromPv({}));  // all zeros: not located
}

TEST(Hl2ssPv, TheSubsystemStartIsModeThreeWithItsCaptureOptions) {
  Bytes expected = {0x07, 0, 1, 0, 0, 0, 0, 0};
  f32(expected, 0.9f), f32(expected, 0), f32(expected, 0);
  le(expected, 0, 4), le(expected, 1, 4);
  EXPECT_EQ(startPvSubsystemRequest(), expected);
  EXPECT_EQ(expected.size(), 1 + kPvSubsystemOptionsBytes);
}

}  // namespace
}  // namespace hipnav::devices::hl2ss
