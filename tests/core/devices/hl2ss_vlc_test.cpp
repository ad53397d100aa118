// The VLC grey cameras through hl2ss: the raw payload against hand-written bytes, the calibration reply's sizes,
// and the upright turn: a point projected into the sent image lands, after the turn, where the turned pinhole and
// camera frame project it; the emulator's calibration of an upright camera turns back into that camera, its images
// round trip bit for bit, and the undistortion maps a real headset sends are applied.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "base/error.h"
#include "geometry/rigid3.h"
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

// An upright pinhole whose values survive f32 (as the simulator's HoloLens 2 pair has), somewhere on the rig.
const sensors::PinholeIntrinsics kUpright{480, 640, 450, 450, 239.5, 319.5, {}};
geometry::Rigid3 uprightFromRig() {
  return geometry::Rigid3(Eigen::AngleAxisd(0.2, Eigen::Vector3d(0.3, -1, 0.2).normalized()).toRotationMatrix(), {-48.25, 12.5, 3.75});
}

// Where a rig point lands in the image a headset sends, read from the calibration's bytes as hl2ss's clients do:
// p_camera = p_rig M (row vectors, metres), then K.
Eigen::Vector2d sentPixel(const VlcCalibration& c, const Eigen::Vector3d& rig_mm) {
  Eigen::Matrix4d m;
  for (int i = 0; i < 16; ++i) m(i / 4, i % 4) = c.extrinsics[static_cast<std::size_t>(i)];
  const Eigen::RowVector4d p = Eigen::RowVector4d(rig_mm.x() / 1000, rig_mm.y() / 1000, rig_mm.z() / 1000, 1) * m;
  return {c.intrinsics[2] + c.intrinsics[0] * p.x() / p.z(), c.intrinsics[3] + c.intrinsics[1] * p.y() / p.z()};
}

TEST(Hl2ssVlc, TheEmulatorsCalibrationTurnsBackIntoTheUprightCamera) {
  for (const Port port : {Port::vlc_left_front, Port::vlc_right_front}) {
    const VlcCalibration c = vlcCalibrationOf(kUpright, uprightFromRig(), port);
    const VlcUprightCamera camera = uprightCamera(c, port);
    EXPECT_EQ(camera.intrinsics, kUpright);
    EXPECT_FALSE(camera.undistort);
    EXPECT_LT(geometry::translationDistance(camera.camera_from_rig, uprightFromRig()), 1e-4);
    EXPECT_LT(geometry::rotationDistance(camera.camera_from_rig, uprightFromRig()), 1e-6);
    // A point in front of the camera: where the sent image has it, the upright image has it turned.
    const Eigen::Vector3d rig_point = uprightFromRig().inverse() * Eigen::Vector3d(-70, 110, 650);
    const Eigen::Vector2d sent = sentPixel(c, rig_point);
    sensors::ImageU8 image(kVlcWidth, kVlcHeight, 1, 0);
    image.at(static_cast<int>(std::lround(sent.y())), static_cast<int>(std::lround(sent.x()))) = 255;
    const sensors::ImageU8 upright = uprightImage(image, camera);
    const Eigen::Vector3d q = camera.camera_from_rig * rig_point;
    const int col = static_cast<int>(std::lround(kUpright.cx + kUpright.fx * q.x() / q.z()));
    const int row = static_cast<int>(std::lround(kUpright.cy + kUpright.fy * q.y() / q.z()));
    EXPECT_EQ(upright.at(row, col), 255) << (port == Port::vlc_left_front ? "left-front" : "right-front");
    // The emulator's sideways image turns back bit for bit.
    sensors::ImageU8 grey(480, 640);
    for (std::size_t i = 0; i < grey.data.size(); ++i) grey.data[i] = static_cast<std::uint8_t>(i * 7 % 251);
    EXPECT_TRUE(uprightImage(sidewaysImage(grey, port), camera).data == grey.data);
  }
  EXPECT_THROW(vlcCalibrationOf({640, 480, 450, 450, 319.5, 239.5, {}}, uprightFromRig(), Port::vlc_left_front), InvalidInput);
  EXPECT_THROW(sidewaysImage(sensors::ImageU8(640, 480), Port::vlc_left_front), InvalidInput);
}

// A real headset's maps undistort the sent image to K before the turn: here a map that reads two columns to the
// right, so the upright image is the sent one moved by two pixels.
TEST(Hl2ssVlc, TheUndistortionMapsAreAppliedBeforeTheTurn) {
  VlcCalibration c = vlcCalibrationOf(kUpright, uprightFromRig(), Port::vlc_left_front);
  for (float& x : c.mapx) x += 2;
  const VlcUprightCamera camera = uprightCamera(c, Port::vlc_left_front);
  ASSERT_TRUE(camera.undistort);
  sensors::ImageU8 sent(kVlcWidth, kVlcHeight, 1, 0);
  sent.at(100, 302) = 200;
  const sensors::ImageU8 expected = turnImage([] {
    sensors::ImageU8 moved(kVlcWidth, kVlcHeight, 1, 0);
    moved.at(100, 300) = 200;
    return moved;
  }(), QuarterTurn::clockwise);
  EXPECT_TRUE(uprightImage(sent, camera).data == expected.data);
  c.mapy[5] = NAN;
  try {
    uprightCamera(c, Port::vlc_left_front);
    FAIL();
  } catch (const InvalidInput& e) {
    EXPECT_THAT(e.what(), HasSubstr("mapx/mapy: a value far outside the image (nan)"));
  }
}

}  // namespace
}  // namespace hipnav::devices::hl2ss
