// The VLC grey cameras through hl2ss: the raw payload against hand-written bytes, the calibration reply's sizes,
// and the upright turn: a point projected into the sent image lands, after the turn, where the turned pinhole and
// camera frame project it.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "base/error.h"
#include "core/devices/hl2ss_test_bytes.h"
#include "devices/hl2ss/vlc.h"

namespace hipnav::devices::hl2ss {
namespace {

using ::testing::HasSubstr;
using test::Bytes;
using test::le;

TEST(Hl2ssVlc, RawPayloadIsTheImageThenItsMetadata) {
  Bytes b(kVlcPixels, 0);
  b[2 * kVlcWidth + 5] = 200;  // row 2, col 5
  le(b, 0x0102030405060708ULL, 8);
  le(b, 33000, 8);
  le(b, 7, 4);
  le(b, 0, 4);
  const VlcFrame f = decodeVlcRawPayload(b);
  EXPECT_EQ(f.image.width, 640);
  EXPECT_EQ(f.image.at(2, 5), 200);
  EXPECT_EQ(f.sensor_ticks, 0x0102030405060708ULL);
  EXPECT_EQ(f.exposure, 33000u);
  EXPECT_EQ(f.gain, 7u);
  EXPECT_EQ(encodeVlcRawPayload(f), b);
  b.pop_back();
  try {
    decodeVlcRawPayload(b);
    FAIL();
  } catch (const InvalidInput& e) {
    EXPECT_THAT(e.what(), HasSubstr("307223 bytes, 307224 expected"));
  }
  EXPECT_THROW(decodeVlcCalibration(Bytes(100)), InvalidInput);
}

TEST(Hl2ssVlc, TheUprightTurnMovesImageAndPinholeTogether) {
  const sensors::PinholeIntrinsics sent{kVlcWidth, kVlcHeight, 362.5, 364.0, 322.1, 241.7, {}};
  const Eigen::Vector3d p(-80, 35, 600);  // a point in the sent camera's frame
  const double col = sent.cx + sent.fx * p.x() / p.z(), row = sent.cy + sent.fy * p.y() / p.z();
  for (const QuarterTurn turn : {QuarterTurn::clockwise, QuarterTurn::anticlockwise}) {
    sensors::ImageU8 image(kVlcWidth, kVlcHeight, 1, 0);
    image.at(static_cast<int>(std::lround(row)), static_cast<int>(std::lround(col))) = 255;
    const sensors::ImageU8 turned = turnImage(image, turn);
    ASSERT_EQ(turned.width, 480);
    ASSERT_EQ(turned.height, 640);
    int bright_row = -1, bright_col = -1;
    for (int r = 0; r < turned.height; ++r)
      for (int c = 0; c < turned.width; ++c)
        if (turned.at(r, c) == 255) bright_row = r, bright_col = c;
    const sensors::PinholeIntrinsics k = turnIntrinsics(sent, turn);
    const Eigen::Vector3d q = turnedFromCamera(turn) * p;
    EXPECT_NEAR(k.cx + k.fx * q.x() / q.z(), bright_col, 0.5) << (turn == QuarterTurn::clockwise ? "clockwise" : "anticlockwise");
    EXPECT_NEAR(k.cy + k.fy * q.y() / q.z(), bright_row, 0.5);
  }
  EXPECT_EQ(uprightTurn(Port::vlc_left_front), QuarterTurn::clockwise);
  EXPECT_EQ(uprightTurn(Port::vlc_right_front), QuarterTurn::anticlockwise);
  EXPECT_THROW(uprightTurn(Port::ahat), InvalidInput);
}

}  // namespace
}  // namespace hipnav::devices::hl2ss
