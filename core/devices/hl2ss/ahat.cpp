// AHAT payloads and calibration (layouts: docs/notes/hl2ss-protocol.md; hl2ss 9a70fad2 stream_rm_zht.cpp,
// encoder_rm_zht.cpp, viewer/hl2ss.py).
#include "devices/hl2ss/ahat.h"

#include <algorithm>
#include <cmath>

#include "base/error.h"
#include "devices/hl2ss/bytes.h"

namespace hipnav::devices::hl2ss {

namespace {
constexpr std::uint32_t kImageBytes = 2 * kAhatPixels;

void readImage(ByteReader& r, sensors::ImageU16& image, const char* field) {
  image = sensors::ImageU16(kAhatWidth, kAhatHeight);
  const auto bytes = r.bytes(kImageBytes, field);
  for (std::size_t i = 0; i < kAhatPixels; ++i)
    image.data[i] = static_cast<std::uint16_t>(bytes[2 * i] | (bytes[2 * i + 1] << 8));
}
}  // namespace

AhatFrame decodeAhatRawPayload(std::span<const std::uint8_t> payload) {
  ByteReader r(payload, "hl2ss AHAT payload");
  const std::uint32_t size_z = r.u32("size_z"), size_ab = r.u32("size_ab");
  if (size_z != 0)
    throw InvalidInput("hl2ss AHAT payload: size_z: " + std::to_string(size_z) + " bytes of Zdepth (the raw profile sends 0)");
  if (size_ab != 2 * kImageBytes)
    throw InvalidInput("hl2ss AHAT payload: size_ab: " + std::to_string(size_ab) + " bytes, " + std::to_string(2 * kImageBytes) +
                       " expected for raw depth and active brightness (an H.26x stream?)");
  if (payload.size() != 8 + size_ab + 8)
    throw InvalidInput("hl2ss AHAT payload: " + std::to_string(payload.size()) + " bytes, " + std::to_string(8 + size_ab + 8) +
                       " expected (sizes, images, sensor ticks)");
  AhatFrame f;
  readImage(r, f.depth_mm, "depth");
  readImage(r, f.active_brightness, "active brightness");
  f.sensor_ticks = r.u64("sensor ticks");
  return f;
}

std::vector<std::uint8_t> encodeAhatRawPayload(const AhatFrame& f) {
  if (f.depth_mm.width != kAhatWidth || f.depth_mm.height != kAhatHeight || f.active_brightness.width != kAhatWidth ||
      f.active_brightness.height != kAhatHeight)
    throw InvalidInput("hl2ss AHAT payload: the images must be 512 x 512");
  ByteWriter w;
  w.data().reserve(16 + 2 * kImageBytes);
  w.u32(0);
  w.u32(2 * kImageBytes);
  for (std::uint16_t d : f.depth_mm.data) w.u16(d >= kAhatInvalidDepth ? 0 : d);
  for (std::uint16_t a : f.active_brightness.data) w.u16(a);
  w.u64(f.sensor_ticks);
  return std::move(w.data());
}

Yuv420Image ahatPictureOf(const AhatFrame& f) {
  if (f.depth_mm.width != kAhatWidth || f.depth_mm.height != kAhatHeight || f.active_brightness.width != kAhatWidth ||
      f.active_brightness.height != kAhatHeight)
    throw InvalidInput("hl2ss AHAT picture: the images must be 512 x 512");
  std::vector<std::uint8_t> nv12(kAhatPixels * 3 / 2);
  for (std::size_t i = 0; i < kAhatPixels; ++i) {
    const std::uint16_t d = f.depth_mm.data[i];
    nv12[i] = static_cast<std::uint8_t>((d >= kAhatInvalidDepth ? 0 : d) >> 2);
  }
  for (std::size_t k = 0; k < kAhatPixels / 2; ++k)  // the chroma bytes: every other AB pixel
    nv12[kAhatPixels + k] = static_cast<std::uint8_t>(std::min(255.0f, std::sqrt(static_cast<float>(f.active_brightness.data[2 * k]))));
  return yuv420FromNv12(nv12, kAhatWidth, kAhatHeight);
}

AhatFrame ahatFrameOfPicture(const Yuv420Image& picture, std::uint64_t sensor_ticks) {
  if (picture.width != kAhatWidth || picture.height != kAhatHeight)
    throw InvalidInput("hl2ss AHAT picture: " + std::to_string(picture.width) + " x " + std::to_string(picture.height) + ", 512 x 512 expected");
  AhatFrame f;
  f.depth_mm = sensors::ImageU16(kAhatWidth, kAhatHeight);
  f.active_brightness = sensors::ImageU16(kAhatWidth, kAhatHeight);
  f.sensor_ticks = sensor_ticks;
  f.depth_step_mm = 4;
  for (std::size_t i = 0; i < kAhatPixels; ++i) f.depth_mm.data[i] = static_cast<std::uint16_t>(4 * picture.y[i]);
  for (std::size_t j = 0; j < picture.u.size(); ++j) {  // chroma sample j: AB pixels 4j .. 4j + 3 in raster order
    const auto u = static_cast<std::uint16_t>(picture.u[j] * picture.u[j]);
    const auto v = static_cast<std::uint16_t>(picture.v[j] * picture.v[j]);
    std::uint16_t* ab = f.active_brightness.data.data() + 4 * j;
    ab[0] = ab[1] = u;
    ab[2] = ab[3] = v;
  }
  return f;
}

AhatCodedPayload splitAhatCodedPayload(std::span<const std::uint8_t> payload) {
  ByteReader r(payload, "hl2ss AHAT payload");
  const std::uint32_t size_z = r.u32("size_z"), size_ab = r.u32("size_ab");
  if (size_z != 0)
    throw InvalidInput("hl2ss AHAT payload: size_z: " + std::to_string(size_z) + " bytes of Zdepth (the profile 'same' sends 0)");
  if (size_ab == 0) throw InvalidInput("hl2ss AHAT payload: size_ab: 0 (no picture)");
  if (payload.size() != 8 + std::size_t{size_ab} + 8)
    throw InvalidInput("hl2ss AHAT payload: " + std::to_string(payload.size()) + " bytes, " + std::to_string(8 + std::size_t{size_ab} + 8) +
                       " expected (sizes, the access unit, sensor ticks)");
  AhatCodedPayload p;
  p.access_unit = r.bytes(size_ab, "access unit");
  p.sensor_ticks = r.u64("sensor ticks");
  return p;
}

std::vector<std::uint8_t> encodeAhatCodedPayload(std::span<const std::uint8_t> unit, std::uint64_t sensor_ticks) {
  ByteWriter w;
  w.u32(0);
  w.u32(static_cast<std::uint32_t>(unit.size()));
  w.bytes(unit);
  w.u64(sensor_ticks);
  return std::move(w.data());
}

AhatCalibration decodeAhatCalibration(std::span<const std::uint8_t> reply) {
  if (reply.size() != 4 * kAhatCalibrationFloats)
    throw InvalidInput("hl2ss AHAT calibration: " + std::to_string(reply.size()) + " bytes, " + std::to_string(4 * kAhatCalibrationFloats) +
                       " expected (uv2x, uv2y, extrinsics, scale, alias, mapx, mapy, K)");
  ByteReader r(reply, "hl2ss AHAT calibration");
  AhatCalibration c;
  c.uv2x = r.f32s(kAhatPixels, "uv2x");
  c.uv2y = r.f32s(kAhatPixels, "uv2y");
  for (float& v : c.extrinsics) v = r.f32("extrinsics");
  c.scale = r.f32("scale");
  c.alias = r.f32("alias");
  c.mapx = r.f32s(kAhatPixels, "mapx");
  c.mapy = r.f32s(kAhatPixels, "mapy");
  for (float& v : c.intrinsics) v = r.f32("K");
  for (const auto* v : {&c.uv2x, &c.uv2y})
    for (float x : *v)
      if (!std::isfinite(x)) throw InvalidInput("hl2ss AHAT calibration: uv2x/uv2y: not finite");
  if (!(c.scale > 0) || !(c.alias > 0) || !std::isfinite(c.scale) || !std::isfinite(c.alias))
    throw InvalidInput("hl2ss AHAT calibration: scale and alias must be positive");
  cameraFromRig(c);  // throws for extrinsics that are not rigid
  return c;
}

std::vector<std::uint8_t> encodeAhatCalibration(const AhatCalibration& c) {
  if (c.uv2x.size() != kAhatPixels || c.uv2y.size() != kAhatPixels || c.mapx.size() != kAhatPixels || c.mapy.size() != kAhatPixels)
    throw InvalidInput("hl2ss AHAT calibration: each map must have 512 x 512 values");
  ByteWriter w;
  w.data().reserve(4 * kAhatCalibrationFloats);
  w.f32s(c.uv2x);
  w.f32s(c.uv2y);
  w.f32s(c.extrinsics);
  w.f32(c.scale);
  w.f32(c.alias);
  w.f32s(c.mapx);
  w.f32s(c.mapy);
  w.f32s(c.intrinsics);
  return std::move(w.data());
}

geometry::Rigid3 cameraFromRig(const AhatCalibration& c) {
  // The same float4x4 convention as a frame's pose: rig to camera, p_camera = p_rig * M.
  std::optional<geometry::Rigid3> t;
  try {
    t = worldFromRig(c.extrinsics);
  } catch (const InvalidInput& e) {
    throw InvalidInput(std::string("hl2ss AHAT calibration: extrinsics: ") + e.what());
  }
  if (!t) throw InvalidInput("hl2ss AHAT calibration: extrinsics: all zeros");
  return *t;
}

namespace {
double centreCol() { return (kAhatWidth - 1) / 2.0; }
double centreRow() { return (kAhatHeight - 1) / 2.0; }
double distanceFromCentre(int row, int col) { return std::hypot(row - centreRow(), col - centreCol()); }
}  // namespace

sensors::UnprojectionMap ahatUnprojection(const AhatCalibration& c) {
  sensors::UnprojectionMap map;
  map.u = sensors::ImageF32(kAhatWidth, kAhatHeight);
  map.v = sensors::ImageF32(kAhatWidth, kAhatHeight);
  map.depth_along_ray = true;
  map.valid_centre_col = centreCol();
  map.valid_centre_row = centreRow();
  double nearest_invalid = INFINITY;
  for (int row = 0; row < kAhatHeight; ++row)
    for (int col = 0; col < kAhatWidth; ++col) {
      const std::size_t i = static_cast<std::size_t>(row) * kAhatWidth + static_cast<std::size_t>(col);
      map.u.at(row, col) = c.uv2x[i];
      map.v.at(row, col) = c.uv2y[i];
      if (c.uv2x[i] == 0 && c.uv2y[i] == 0) nearest_invalid = std::min(nearest_invalid, distanceFromCentre(row, col));
    }
  if (nearest_invalid < 1) throw InvalidInput("hl2ss AHAT calibration: uv2x/uv2y: no ray at the image centre");
  double radius = 0;
  for (int row = 0; row < kAhatHeight; ++row)
    for (int col = 0; col < kAhatWidth; ++col)
      if (const double d = distanceFromCentre(row, col); d < nearest_invalid) radius = std::max(radius, d);
  map.valid_radius_px = radius;
  return map;
}

AhatCalibration ahatCalibrationOf(const sensors::UnprojectionMap& map, const geometry::Rigid3& camera_from_rig) {
  if (map.u.width != kAhatWidth || map.u.height != kAhatHeight || !map.depth_along_ray)
    throw InvalidInput("hl2ss AHAT calibration: the map must be 512 x 512 with depth along the ray");
  AhatCalibration c;
  c.uv2x.assign(kAhatPixels, 0);
  c.uv2y.assign(kAhatPixels, 0);
  c.mapx.resize(kAhatPixels);
  c.mapy.resize(kAhatPixels);
  for (int row = 0; row < kAhatHeight; ++row)
    for (int col = 0; col < kAhatWidth; ++col) {
      const std::size_t i = static_cast<std::size_t>(row) * kAhatWidth + static_cast<std::size_t>(col);
      if (map.isValidPixel(row, col)) c.uv2x[i] = map.u.at(row, col), c.uv2y[i] = map.v.at(row, col);
      c.mapx[i] = static_cast<float>(col);
      c.mapy[i] = static_cast<float>(row);
    }
  const double fx = 1.0 / (map.u.at(0, 1) - map.u.at(0, 0)), fy = 1.0 / (map.v.at(1, 0) - map.v.at(0, 0));
  c.intrinsics = {static_cast<float>(fx), static_cast<float>(fy), static_cast<float>(-map.u.at(0, 0) * fx),
                  static_cast<float>(-map.v.at(0, 0) * fy)};
  c.extrinsics = encodePose(camera_from_rig);
  return c;
}

sensors::TofFrame tofFrameOf(AhatFrame frame, std::shared_ptr<const sensors::UnprojectionMap> map, const sensors::FrameHeader& header) {
  sensors::TofFrame f;
  f.header = header;
  f.sensor = sensors::hololens2Ahat();
  f.sensor.depth_step_mm = frame.depth_step_mm;
  f.reflectivity = std::move(frame.active_brightness);
  f.depth_mm = std::move(frame.depth_mm);
  f.unprojection = std::move(map);
  return f;
}

AhatFrame ahatFrameOf(const sensors::TofFrame& frame) {
  for (const auto* image : {&frame.depth_mm, &frame.reflectivity})
    if (image->width != kAhatWidth || image->height != kAhatHeight || image->channels != 1)
      throw InvalidInput("hl2ss: an AHAT frame is 512 x 512 x 1, not " + std::to_string(image->width) + " x " +
                         std::to_string(image->height) + " x " + std::to_string(image->channels));
  return {frame.depth_mm, frame.reflectivity, static_cast<std::uint64_t>(frame.header.device_time_ns / 100)};
}

}  // namespace hipnav::devices::hl2ss
