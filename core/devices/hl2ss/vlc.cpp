// VLC payloads, calibration and the upright turn (layouts: docs/notes/hl2ss-protocol.md; hl2ss 9a70fad2
// stream_rm_vlc.cpp, viewer/hl2ss.py decode_rm_vlc, viewer/hl2ss_3dcv.py rm_vlc_rotate_*).
#include "devices/hl2ss/vlc.h"

#include <Eigen/Core>
#include <cmath>

#include "base/error.h"
#include "devices/hl2ss/bytes.h"

namespace hipnav::devices::hl2ss {

namespace {
constexpr std::size_t kVlcMetadataBytes = 24;
}  // namespace

VlcFrame decodeVlcRawPayload(std::span<const std::uint8_t> payload) {
  if (payload.size() != kVlcPixels + kVlcMetadataBytes)
    throw InvalidInput("hl2ss VLC payload: " + std::to_string(payload.size()) + " bytes, " + std::to_string(kVlcPixels + kVlcMetadataBytes) +
                       " expected for a raw 640 x 480 image and its metadata (an H.26x stream?)");
  ByteReader r(payload, "hl2ss VLC payload");
  VlcFrame f;
  f.image = sensors::ImageU8(kVlcWidth, kVlcHeight);
  const auto pixels = r.bytes(kVlcPixels, "image");
  std::copy(pixels.begin(), pixels.end(), f.image.data.begin());
  f.sensor_ticks = r.u64("sensor ticks");
  f.exposure = r.u64("exposure");
  f.gain = r.u32("gain");
  (void)r.u32("reserved");
  return f;
}

std::vector<std::uint8_t> encodeVlcRawPayload(const VlcFrame& f) {
  if (f.image.width != kVlcWidth || f.image.height != kVlcHeight || f.image.channels != 1)
    throw InvalidInput("hl2ss VLC payload: the image must be 640 x 480, one channel");
  ByteWriter w;
  w.data().reserve(kVlcPixels + kVlcMetadataBytes);
  w.bytes(f.image.data);
  w.u64(f.sensor_ticks);
  w.u64(f.exposure);
  w.u32(f.gain);
  w.u32(0);
  return std::move(w.data());
}

VlcCalibration decodeVlcCalibration(std::span<const std::uint8_t> reply) {
  if (reply.size() != 4 * kVlcCalibrationFloats)
    throw InvalidInput("hl2ss VLC calibration: " + std::to_string(reply.size()) + " bytes, " + std::to_string(4 * kVlcCalibrationFloats) +
                       " expected (uv2x, uv2y, extrinsics, mapx, mapy, K)");
  ByteReader r(reply, "hl2ss VLC calibration");
  VlcCalibration c;
  c.uv2x = r.f32s(kVlcPixels, "uv2x");
  c.uv2y = r.f32s(kVlcPixels, "uv2y");
  for (float& v : c.extrinsics) v = r.f32("extrinsics");
  c.mapx = r.f32s(kVlcPixels, "mapx");
  c.mapy = r.f32s(kVlcPixels, "mapy");
  for (float& v : c.intrinsics) v = r.f32("K");
  for (float v : c.intrinsics)
    if (!std::isfinite(v)) throw InvalidInput("hl2ss VLC calibration: K: not finite");
  if (!(c.intrinsics[0] > 0 && c.intrinsics[1] > 0)) throw InvalidInput("hl2ss VLC calibration: K: the focal lengths must be positive");
  try {
    if (!worldFromRig(c.extrinsics)) throw InvalidInput("all zeros");
  } catch (const InvalidInput& e) {
    throw InvalidInput(std::string("hl2ss VLC calibration: extrinsics: ") + e.what());
  }
  return c;
}

std::vector<std::uint8_t> encodeVlcCalibration(const VlcCalibration& c) {
  if (c.uv2x.size() != kVlcPixels || c.uv2y.size() != kVlcPixels || c.mapx.size() != kVlcPixels || c.mapy.size() != kVlcPixels)
    throw InvalidInput("hl2ss VLC calibration: each map must have 640 x 480 values");
  ByteWriter w;
  w.data().reserve(4 * kVlcCalibrationFloats);
  w.f32s(c.uv2x);
  w.f32s(c.uv2y);
  w.f32s(c.extrinsics);
  w.f32s(c.mapx);
  w.f32s(c.mapy);
  w.f32s(c.intrinsics);
  return std::move(w.data());
}

QuarterTurn uprightTurn(Port camera) {
  switch (camera) {
    case Port::vlc_left_front:
    case Port::vlc_right_right: return QuarterTurn::clockwise;
    case Port::vlc_left_left:
    case Port::vlc_right_front: return QuarterTurn::anticlockwise;
    default: throw InvalidInput("hl2ss: port " + std::to_string(static_cast<int>(camera)) + " is not a VLC camera's");
  }
}

sensors::ImageU8 turnImage(const sensors::ImageU8& in, QuarterTurn turn) {
  sensors::ImageU8 out(in.height, in.width);  // width and height swap
  for (int row = 0; row < out.height; ++row)
    for (int col = 0; col < out.width; ++col)
      out.at(row, col) = turn == QuarterTurn::clockwise ? in.at(in.height - 1 - col, row) : in.at(col, in.width - 1 - row);
  return out;
}

sensors::PinholeIntrinsics turnIntrinsics(const sensors::PinholeIntrinsics& k, QuarterTurn turn) {
  if (k.distortion != std::array<double, 5>{}) throw InvalidInput("hl2ss VLC: only an undistorted pinhole can be turned");
  sensors::PinholeIntrinsics t;
  t.width = k.height;
  t.height = k.width;
  t.fx = k.fy;
  t.fy = k.fx;
  if (turn == QuarterTurn::clockwise) {
    t.cx = (k.height - 1) - k.cy;  // the new column counts the old rows from the bottom
    t.cy = k.cx;
  } else {
    t.cx = k.cy;
    t.cy = (k.width - 1) - k.cx;  // the new row counts the old columns from the right
  }
  return t;
}

geometry::Rigid3 turnedFromCamera(QuarterTurn turn) {
  Eigen::Matrix3d r;
  if (turn == QuarterTurn::clockwise) r << 0, -1, 0, 1, 0, 0, 0, 0, 1;  // x' = -y, y' = x
  else r << 0, 1, 0, -1, 0, 0, 0, 0, 1;                                  // x' = y, y' = -x
  return geometry::Rigid3(r, Eigen::Vector3d::Zero());
}

}  // namespace hipnav::devices::hl2ss
