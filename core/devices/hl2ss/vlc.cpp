// VLC payloads, calibration and the upright turn (layouts: docs/notes/hl2ss-protocol.md; hl2ss 9a70fad2
// stream_rm_vlc.cpp, viewer/hl2ss.py decode_rm_vlc, viewer/hl2ss_3dcv.py rm_vlc_rotate_*).
#include "devices/hl2ss/vlc.h"

#include <Eigen/Core>
#include <cmath>
#include <opencv2/imgproc.hpp>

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

std::optional<VlcFrame> decodeVlcCodedPayload(std::span<const std::uint8_t> payload, VideoDecoder& decoder) {
  if (payload.size() <= kVlcMetadataBytes)
    throw InvalidInput("hl2ss VLC payload: " + std::to_string(payload.size()) + " bytes, no access unit before the 24 bytes of metadata");
  ByteReader r(payload.subspan(payload.size() - kVlcMetadataBytes), "hl2ss VLC metadata");
  VlcFrame f;
  f.sensor_ticks = r.u64("sensor ticks");
  f.exposure = r.u64("exposure");
  f.gain = r.u32("gain");
  const std::optional<Yuv420Image> picture = decoder.decode(payload.first(payload.size() - kVlcMetadataBytes));
  if (!picture) return std::nullopt;
  if (picture->width != kVlcWidth || picture->height != kVlcHeight)
    throw InvalidInput("hl2ss VLC payload: a " + std::to_string(picture->width) + " x " + std::to_string(picture->height) + " picture, 640 x 480 expected");
  f.image = sensors::ImageU8(kVlcWidth, kVlcHeight);
  f.image.data = picture->y;
  return f;
}

std::vector<std::uint8_t> encodeVlcCodedPayload(const VlcFrame& f, VideoEncoder& encoder) {
  if (f.image.width != kVlcWidth || f.image.height != kVlcHeight || f.image.channels != 1)
    throw InvalidInput("hl2ss VLC payload: the image must be 640 x 480, one channel");
  Yuv420Image picture = makeYuv420(kVlcWidth, kVlcHeight);  // grey: chroma 128, as the server's NV12
  picture.y = f.image.data;
  ByteWriter w;
  w.bytes(encoder.encode(picture));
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

QuarterTurn opposite(QuarterTurn turn) { return turn == QuarterTurn::clockwise ? QuarterTurn::anticlockwise : QuarterTurn::clockwise; }

namespace {

geometry::Rigid3 sentCameraFromRig(const VlcCalibration& c) {
  const std::optional<geometry::Rigid3> t = worldFromRig(c.extrinsics);  // the same float4x4 convention as a pose
  if (!t) throw InvalidInput("hl2ss VLC calibration: extrinsics: all zeros");
  return *t;
}

bool identityMaps(const VlcCalibration& c) {
  for (int row = 0; row < kVlcHeight; ++row)
    for (int col = 0; col < kVlcWidth; ++col) {
      const std::size_t i = static_cast<std::size_t>(row) * kVlcWidth + static_cast<std::size_t>(col);
      if (c.mapx[i] != static_cast<float>(col) || c.mapy[i] != static_cast<float>(row)) return false;
    }
  return true;
}

}  // namespace

VlcUprightCamera uprightCamera(const VlcCalibration& c, Port camera) {
  const QuarterTurn turn = uprightTurn(camera);
  VlcUprightCamera u;
  u.port = camera;
  const sensors::PinholeIntrinsics sent{kVlcWidth, kVlcHeight, c.intrinsics[0], c.intrinsics[1], c.intrinsics[2], c.intrinsics[3], {}};
  u.intrinsics = turnIntrinsics(sent, turn);
  u.camera_from_rig = turnedFromCamera(turn) * sentCameraFromRig(c);
  u.undistort = !identityMaps(c);
  if (u.undistort) {
    for (const auto* map : {&c.mapx, &c.mapy})
      for (float v : *map)
        if (!(std::abs(v) < 1e4))  // beyond the image is allowed (those pixels stay black); NaN and far out are not
          throw InvalidInput("hl2ss VLC calibration: mapx/mapy: a value far outside the image (" + std::to_string(v) + ")");
    u.mapx = c.mapx;
    u.mapy = c.mapy;
  }
  return u;
}

sensors::ImageU8 uprightImage(const sensors::ImageU8& sent, const VlcUprightCamera& camera) {
  if (sent.width != kVlcWidth || sent.height != kVlcHeight || sent.channels != 1)
    throw InvalidInput("hl2ss VLC: an image is 640 x 480, one channel");
  if (!camera.undistort) return turnImage(sent, uprightTurn(camera.port));
  sensors::ImageU8 undistorted(kVlcWidth, kVlcHeight);
  const cv::Mat in(kVlcHeight, kVlcWidth, CV_8UC1, const_cast<std::uint8_t*>(sent.data.data()));
  const cv::Mat mapx(kVlcHeight, kVlcWidth, CV_32FC1, const_cast<float*>(camera.mapx.data()));
  const cv::Mat mapy(kVlcHeight, kVlcWidth, CV_32FC1, const_cast<float*>(camera.mapy.data()));
  cv::Mat out(kVlcHeight, kVlcWidth, CV_8UC1, undistorted.data.data());
  cv::remap(in, out, mapx, mapy, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
  return turnImage(undistorted, uprightTurn(camera.port));
}

VlcCalibration vlcCalibrationOf(const sensors::PinholeIntrinsics& upright, const geometry::Rigid3& upright_from_rig, Port camera) {
  if (upright.width != kVlcHeight || upright.height != kVlcWidth)
    throw InvalidInput("hl2ss VLC: an upright camera is 480 x 640, not " + std::to_string(upright.width) + " x " + std::to_string(upright.height));
  const QuarterTurn back = opposite(uprightTurn(camera));
  const sensors::PinholeIntrinsics k = turnIntrinsics(upright, back);  // throws for distortion
  VlcCalibration c;
  c.uv2x.resize(kVlcPixels);
  c.uv2y.resize(kVlcPixels);
  c.mapx.resize(kVlcPixels);
  c.mapy.resize(kVlcPixels);
  for (int row = 0; row < kVlcHeight; ++row)
    for (int col = 0; col < kVlcWidth; ++col) {
      const std::size_t i = static_cast<std::size_t>(row) * kVlcWidth + static_cast<std::size_t>(col);
      c.uv2x[i] = static_cast<float>((col - k.cx) / k.fx);
      c.uv2y[i] = static_cast<float>((row - k.cy) / k.fy);
      c.mapx[i] = static_cast<float>(col);
      c.mapy[i] = static_cast<float>(row);
    }
  c.intrinsics = {static_cast<float>(k.fx), static_cast<float>(k.fy), static_cast<float>(k.cx), static_cast<float>(k.cy)};
  c.extrinsics = encodePose(turnedFromCamera(back) * upright_from_rig);  // the sideways camera's
  return c;
}

sensors::ImageU8 sidewaysImage(const sensors::ImageU8& upright, Port camera) {
  if (upright.width != kVlcHeight || upright.height != kVlcWidth || upright.channels != 1)
    throw InvalidInput("hl2ss VLC: an upright image is 480 x 640, one channel");
  return turnImage(upright, opposite(uprightTurn(camera)));
}

}  // namespace hipnav::devices::hl2ss
