// PV payloads (layouts: docs/notes/hl2ss-protocol.md; hl2ss 9a70fad2 stream_pv.cpp OnFrameArrived_Mode0 and
// OnEncodingComplete, personal_video.cpp PersonalVideo_GetStride, viewer/hl2ss.py decode_pv and start_subsystem_pv).
#include "devices/hl2ss/pv.h"

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "base/error.h"
#include "devices/hl2ss/bytes.h"

namespace hipnav::devices::hl2ss {

// Ours (+y down, +z forward) to the Windows camera frame (+y up, -z forward): the flip about x, its own inverse.
geometry::Rigid3 windowsCameraFromCamera() {
  return geometry::Rigid3(Eigen::Vector3d(1, -1, -1).asDiagonal().toDenseMatrix(), Eigen::Vector3d::Zero());
}

namespace {

PvMetadata readMetadata(ByteReader& r) {
  PvMetadata m;
  m.fx = r.f32("focal length");
  m.fy = r.f32("focal length");
  m.cx = r.f32("principal point");
  m.cy = r.f32("principal point");
  m.exposure_time = r.u64("exposure time");
  for (auto& v : m.exposure_compensation) v = r.u64("exposure compensation");
  m.lens_position = r.u32("lens position");
  m.focus_state = r.u32("focus state");
  m.iso_speed = r.u32("ISO speed");
  m.white_balance = r.u32("white balance");
  for (auto& v : m.iso_gains) v = r.f32("ISO gains");
  for (auto& v : m.white_balance_gains) v = r.f32("white balance gains");
  m.width = r.u16("width");
  m.height = r.u16("height");
  return m;
}

void writeMetadata(ByteWriter& w, const PvMetadata& m) {
  for (float v : {m.fx, m.fy, m.cx, m.cy}) w.f32(v);
  w.u64(m.exposure_time);
  for (auto v : m.exposure_compensation) w.u64(v);
  for (auto v : {m.lens_position, m.focus_state, m.iso_speed, m.white_balance}) w.u32(v);
  for (float v : m.iso_gains) w.f32(v);
  for (float v : m.white_balance_gains) w.f32(v);
  w.u16(m.width);
  w.u16(m.height);
}

}  // namespace

std::size_t pvStride(int width) { return (static_cast<std::size_t>(width) + 63) & ~static_cast<std::size_t>(63); }

namespace {

// The metadata at the payload's end, checked; what comes before it is the image (raw) or the access unit.
PvMetadata checkedMetadata(std::span<const std::uint8_t> payload) {
  if (payload.size() < kPvMetadataBytes)
    throw InvalidInput("hl2ss PV payload: " + std::to_string(payload.size()) + " bytes, shorter than its 80 bytes of metadata");
  ByteReader meta(payload.subspan(payload.size() - kPvMetadataBytes), "hl2ss PV metadata");
  const PvMetadata m = readMetadata(meta);
  if (m.width == 0 || m.height == 0 || m.width % 2 || m.height % 2)
    throw InvalidInput("hl2ss PV metadata: resolution: " + std::to_string(m.width) + " x " + std::to_string(m.height) + " is not an even, non-zero size");
  for (float v : {m.fx, m.fy})
    if (!(v > 0) || !std::isfinite(v)) throw InvalidInput("hl2ss PV metadata: focal length: must be positive and finite");
  for (float v : {m.cx, m.cy})
    if (!std::isfinite(v)) throw InvalidInput("hl2ss PV metadata: principal point: not finite");
  return m;
}

}  // namespace

PvFrame decodePvRawPayload(std::span<const std::uint8_t> payload) {
  PvFrame f;
  f.metadata = checkedMetadata(payload);
  const PvMetadata& m = f.metadata;
  const std::size_t stride = pvStride(m.width), image_bytes = stride * m.height * 3 / 2;
  if (payload.size() - kPvMetadataBytes != image_bytes)
    throw InvalidInput("hl2ss PV payload: " + std::to_string(payload.size() - kPvMetadataBytes) + " bytes of image, " + std::to_string(image_bytes) +
                       " expected for raw NV12 at " + std::to_string(m.width) + " x " + std::to_string(m.height) + " (an H.26x stream?)");
  f.rgb = sensors::ImageU8(m.width, m.height, 3);
  auto* data = const_cast<std::uint8_t*>(payload.data());
  const cv::Mat y(m.height, m.width, CV_8UC1, data, stride);
  const cv::Mat uv(m.height / 2, m.width / 2, CV_8UC2, data + stride * m.height, stride);
  cv::Mat rgb(m.height, m.width, CV_8UC3, f.rgb.data.data());
  cv::cvtColorTwoPlane(y, uv, rgb, cv::COLOR_YUV2RGB_NV12);
  return f;
}

std::optional<PvFrame> decodePvCodedPayload(std::span<const std::uint8_t> payload, VideoDecoder& decoder) {
  PvFrame f;
  f.metadata = checkedMetadata(payload);
  const PvMetadata& m = f.metadata;
  if (payload.size() == kPvMetadataBytes) throw InvalidInput("hl2ss PV payload: no access unit before the metadata");
  const std::optional<Yuv420Image> picture = decoder.decode(payload.first(payload.size() - kPvMetadataBytes));
  if (!picture) return std::nullopt;
  if (picture->width != m.width || picture->height != m.height)
    throw InvalidInput("hl2ss PV payload: a " + std::to_string(picture->width) + " x " + std::to_string(picture->height) +
                       " picture, the metadata says " + std::to_string(m.width) + " x " + std::to_string(m.height));
  std::vector<std::uint8_t> i420 = picture->y;  // OpenCV's I420: the three planes one after the other
  i420.insert(i420.end(), picture->u.begin(), picture->u.end());
  i420.insert(i420.end(), picture->v.begin(), picture->v.end());
  f.rgb = sensors::ImageU8(m.width, m.height, 3);
  cv::Mat rgb(m.height, m.width, CV_8UC3, f.rgb.data.data());
  cv::cvtColor(cv::Mat(m.height * 3 / 2, m.width, CV_8UC1, i420.data()), rgb, cv::COLOR_YUV2RGB_I420);
  return f;
}

namespace {

// An RGB image as the 4:2:0 picture the headset's camera hands the server (BT.601, as OpenCV converts).
Yuv420Image pictureOfRgb(const sensors::ImageU8& rgb, const PvMetadata& metadata) {
  if (rgb.channels != 3 || rgb.width != metadata.width || rgb.height != metadata.height || rgb.width % 2 || rgb.height % 2)
    throw InvalidInput("hl2ss PV payload: the image must be RGB with the metadata's even resolution");
  const int w = rgb.width, h = rgb.height;
  cv::Mat i420;
  cv::cvtColor(cv::Mat(h, w, CV_8UC3, const_cast<std::uint8_t*>(rgb.data.data())), i420, cv::COLOR_RGB2YUV_I420);
  Yuv420Image picture = makeYuv420(w, h);
  const std::uint8_t* planes = i420.ptr<std::uint8_t>();
  std::copy_n(planes, picture.y.size(), picture.y.begin());
  std::copy_n(planes + picture.y.size(), picture.u.size(), picture.u.begin());
  std::copy_n(planes + picture.y.size() + picture.u.size(), picture.v.size(), picture.v.begin());
  return picture;
}

}  // namespace

std::vector<std::uint8_t> encodePvRawPayload(const sensors::ImageU8& rgb, const PvMetadata& metadata) {
  const Yuv420Image picture = pictureOfRgb(rgb, metadata);
  const std::size_t w = static_cast<std::size_t>(picture.width), h = static_cast<std::size_t>(picture.height), stride = pvStride(picture.width);
  const std::vector<std::uint8_t> packed = nv12FromYuv420(picture);  // rows of w bytes; the server's are `stride`
  std::vector<std::uint8_t> nv12(stride * h * 3 / 2, 0);
  for (std::size_t row = 0; row < h * 3 / 2; ++row) std::copy_n(packed.begin() + static_cast<std::ptrdiff_t>(row * w), w, nv12.begin() + static_cast<std::ptrdiff_t>(row * stride));
  ByteWriter out;
  out.data().reserve(nv12.size() + kPvMetadataBytes);
  out.bytes(nv12);
  writeMetadata(out, metadata);
  return std::move(out.data());
}

std::vector<std::uint8_t> encodePvCodedPayload(const sensors::ImageU8& rgb, const PvMetadata& metadata, VideoEncoder& encoder) {
  ByteWriter out;
  out.bytes(encoder.encode(pictureOfRgb(rgb, metadata)));
  writeMetadata(out, metadata);
  return std::move(out.data());
}

sensors::ColorFrame colorFrameOf(PvFrame frame, const sensors::FrameHeader& header, const std::array<double, 5>& distortion) {
  const PvMetadata& m = frame.metadata;
  return {header, std::move(frame.rgb), {m.width, m.height, m.fx, m.fy, m.cx, m.cy, distortion}};
}

PvCalibration decodePvCalibration(std::span<const std::uint8_t> reply) {
  if (reply.size() != 4 * kPvCalibrationFloats)
    throw InvalidInput("hl2ss PV calibration: " + std::to_string(reply.size()) + " bytes, " + std::to_string(4 * kPvCalibrationFloats) +
                       " expected (focal length, principal point, distortion, projection, extrinsics, MF intrinsics and extrinsics)");
  ByteReader r(reply, "hl2ss PV calibration");
  PvCalibration c;
  const std::pair<const char*, std::span<float>> fields[] = {
      {"focal length", c.focal_length}, {"principal point", c.principal_point}, {"radial distortion", c.radial},
      {"tangential distortion", c.tangential}, {"projection", c.projection}, {"extrinsics", c.extrinsics},
      {"MF intrinsics", c.intrinsics_mf}, {"MF extrinsics", c.extrinsics_mf}};
  for (const auto& [name, values] : fields)
    for (float& v : values) {
      v = r.f32(name);
      if (!std::isfinite(v)) throw InvalidInput(std::string("hl2ss PV calibration: ") + name + ": not finite");
    }
  if (!(c.focal_length[0] > 0 && c.focal_length[1] > 0))
    throw InvalidInput("hl2ss PV calibration: focal length: " + std::to_string(c.focal_length[0]) + ", " +
                       std::to_string(c.focal_length[1]) + " (must be positive)");
  return c;
}

std::vector<std::uint8_t> encodePvCalibration(const PvCalibration& c) {
  ByteWriter w;
  for (const std::span<const float> values : {std::span<const float>(c.focal_length), std::span<const float>(c.principal_point),
                                              std::span<const float>(c.radial), std::span<const float>(c.tangential),
                                              std::span<const float>(c.projection), std::span<const float>(c.extrinsics),
                                              std::span<const float>(c.intrinsics_mf), std::span<const float>(c.extrinsics_mf)})
    w.f32s(values);
  return w.data();
}

std::array<double, 5> pvDistortionOf(const PvCalibration& c) {
  return {c.radial[0], c.radial[1], c.tangential[0], c.tangential[1], c.radial[2]};
}

PvCalibration pvCalibrationOf(const sensors::PinholeIntrinsics& k) {
  PvCalibration c;
  c.focal_length = {static_cast<float>(k.fx), static_cast<float>(k.fy)};
  c.principal_point = {static_cast<float>(k.cx), static_cast<float>(k.cy)};
  const auto& d = k.distortion;  // k1 k2 p1 p2 k3
  c.radial = {static_cast<float>(d[0]), static_cast<float>(d[1]), static_cast<float>(d[4])};
  c.tangential = {static_cast<float>(d[2]), static_cast<float>(d[3])};
  // The pinhole as a row-vector projection (x y z 1) -> (fx x + cx z, fy y + cy z, z, 1), as hl2ss_3dcv writes its
  // intrinsics; identity extrinsics and MF pose (position 0, quaternion x y z w = 0 0 0 1).
  c.projection = {c.focal_length[0], 0, 0, 0, 0, c.focal_length[1], 0, 0, c.principal_point[0], c.principal_point[1], 1, 0, 0, 0, 0, 1};
  c.extrinsics = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  c.intrinsics_mf = {c.focal_length[0], c.focal_length[1], c.principal_point[0], c.principal_point[1]};
  c.extrinsics_mf = {0, 0, 0, 0, 0, 0, 1};
  return c;
}

PvMetadata pvMetadataOf(const sensors::PinholeIntrinsics& k) {
  PvMetadata m;
  m.fx = static_cast<float>(k.fx);
  m.fy = static_cast<float>(k.fy);
  m.cx = static_cast<float>(k.cx);
  m.cy = static_cast<float>(k.cy);
  m.width = static_cast<std::uint16_t>(k.width);
  m.height = static_cast<std::uint16_t>(k.height);
  return m;
}

std::optional<geometry::Rigid3> worldFromPv(const std::array<float, 16>& pose) {
  const std::optional<geometry::Rigid3> world_from_windows_camera = worldFromRig(pose);
  if (!world_from_windows_camera) return std::nullopt;
  return *world_from_windows_camera * windowsCameraFromCamera();
}

std::vector<std::uint8_t> startPvSubsystemRequest() {
  ByteWriter w;
  w.u8(kPvStartSubsystem);
  // enable MRC, hologram composition, recording indicator, video stabilization, blank protected, show mesh, shared
  for (int flag : {0, 1, 0, 0, 0, 0, 0}) w.u8(static_cast<std::uint8_t>(flag));
  w.f32(0.9f);  // global opacity
  w.f32(0.0f);  // output width
  w.f32(0.0f);  // output height
  w.u32(0);     // video stabilization length
  w.u32(1);     // hologram perspective: PV
  return std::move(w.data());
}

}  // namespace hipnav::devices::hl2ss
