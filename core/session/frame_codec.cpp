// Frame bodies: header, then the type's fields in declaration order, little-endian, images as raw rows.
#include "session/frame_codec.h"

#include <algorithm>
#include <limits>

#include "base/error.h"
#include "session/image_coding.h"

namespace hipnav::session::detail {
namespace {

using namespace hipnav::sensors;

constexpr size_t kMaxName = 256;
constexpr size_t kMaxJson = 1u << 20;
constexpr std::uint32_t kMaxJoints = 64;

void putHeader(const FrameHeader& h, ByteWriter& out) {
  out.put(h.sequence);
  out.put(h.device_time_ns);
  out.put(h.host_time_ns);
}
FrameHeader getHeader(ByteReader& in) {
  FrameHeader h;
  h.sequence = in.get<std::uint64_t>();
  h.device_time_ns = in.get<std::int64_t>();
  h.host_time_ns = in.get<std::int64_t>();
  return h;
}

template <typename T>
void putImage(const Image<T>& image, ByteWriter& out) {
  out.put<std::int32_t>(image.width);
  out.put<std::int32_t>(image.height);
  out.put<std::int32_t>(image.channels);
  out.bytes(image.data.data(), image.data.size() * sizeof(T));
}
template <typename T>
Image<T> getImage(ByteReader& in) {
  Image<T> image;
  image.width = in.get<std::int32_t>();
  image.height = in.get<std::int32_t>();
  image.channels = in.get<std::int32_t>();
  if (image.width < 0 || image.height < 0 || image.width > kMaxImageSide || image.height > kMaxImageSide ||
      image.channels < 1 || image.channels > kMaxChannels)
    throw DecodeError("image size " + std::to_string(image.width) + "x" + std::to_string(image.height) + "x" +
                      std::to_string(image.channels) + " is out of range");
  const size_t count = static_cast<size_t>(image.width) * image.height * image.channels;
  if (count * sizeof(T) > kMaxImageBytes) throw DecodeError("image is over 32 MiB");
  if (count * sizeof(T) > in.remaining()) throw DecodeError("image data is truncated");
  image.data.resize(count);
  in.bytes(image.data.data(), count * sizeof(T));
  return image;
}

void putIntrinsics(const PinholeIntrinsics& k, ByteWriter& out) {
  out.put<std::int32_t>(k.width);
  out.put<std::int32_t>(k.height);
  for (double v : {k.fx, k.fy, k.cx, k.cy}) out.put(v);
  for (double v : k.distortion) out.put(v);
}
PinholeIntrinsics getIntrinsics(ByteReader& in) {
  PinholeIntrinsics k;
  k.width = in.get<std::int32_t>();
  k.height = in.get<std::int32_t>();
  k.fx = in.get<double>();
  k.fy = in.get<double>();
  k.cx = in.get<double>();
  k.cy = in.get<double>();
  for (double& v : k.distortion) v = in.get<double>();
  return k;
}

void putPose(const geometry::Rigid3& pose, ByteWriter& out) {
  const Eigen::Quaterniond& q = pose.rotation();
  for (double v : {q.w(), q.x(), q.y(), q.z()}) out.put(v);
  for (int i = 0; i < 3; ++i) out.put(pose.translation()[i]);
}
geometry::Rigid3 getPose(ByteReader& in) {
  const double w = in.get<double>(), x = in.get<double>(), y = in.get<double>(), z = in.get<double>();
  Eigen::Vector3d t;
  for (int i = 0; i < 3; ++i) t[i] = in.get<double>();
  try {
    return geometry::Rigid3(Eigen::Quaterniond(w, x, y, z), t);
  } catch (const std::exception& e) {
    throw DecodeError(std::string("bad pose: ") + e.what());
  }
}

constexpr std::uint8_t kDepthStepFollows = 0x10;  // in a ToF frame's map flag

struct Encoder {
  ByteWriter& out;
  bool include_map;
  const StreamCoding& coding;

  void putU16(const ImageU16& image) { coding.image == ImageCoding::delta16 ? putDelta16(image, out) : putImage(image, out); }
  void putF32(const ImageF32& image) { coding.image == ImageCoding::delta16 ? putDelta32(image, out) : putImage(image, out); }
  void putColour(const ImageU8& image) { coding.image == ImageCoding::jpeg ? putJpeg(image, coding.jpeg_quality, out) : putImage(image, out); }

  void operator()(const TofFrame& f) {
    putHeader(f.header, out);
    out.string(f.sensor.name);
    out.put<std::int32_t>(f.sensor.width);
    out.put<std::int32_t>(f.sensor.height);
    out.put(f.sensor.rate_hz);
    out.put<std::int32_t>(f.sensor.reflectivity_bits);
    const bool with_map = include_map && f.unprojection;
    // 1: a map for depth along the optical axis, 2: for depth along the ray; + 0x10: a depth step follows
    // (docs/recording-format.md).
    const std::uint8_t coarse = f.sensor.depth_step_mm != 1 ? kDepthStepFollows : 0;
    out.put<std::uint8_t>(static_cast<std::uint8_t>((!with_map ? 0 : f.unprojection->depth_along_ray ? 2 : 1) | coarse));
    if (coarse) out.put<std::int32_t>(f.sensor.depth_step_mm);
    if (with_map) {
      out.put(f.unprojection->valid_centre_col);
      out.put(f.unprojection->valid_centre_row);
      out.put(f.unprojection->valid_radius_px);
      putF32(f.unprojection->u);
      putF32(f.unprojection->v);
    }
    putU16(f.reflectivity);
    putU16(f.depth_mm);
  }
  void operator()(const StereoIrFrame& f) {
    putHeader(f.header, out);
    putImage(f.left, out);
    putImage(f.right, out);
    putIntrinsics(f.left_intrinsics, out);
    putIntrinsics(f.right_intrinsics, out);
    putPose(f.right_from_left, out);
  }
  void operator()(const DepthFrame& f) {
    putHeader(f.header, out);
    putU16(f.depth_mm);
    putIntrinsics(f.intrinsics, out);
  }
  void operator()(const ColorFrame& f) {
    putHeader(f.header, out);
    putColour(f.rgb);
    putIntrinsics(f.intrinsics, out);
  }
  void operator()(const RobotState& f) {
    putHeader(f.header, out);
    out.put<std::uint32_t>(static_cast<std::uint32_t>(f.joint_positions_rad.size()));
    for (double q : f.joint_positions_rad) out.put(q);
    putPose(f.base_from_ee, out);
  }
  void operator()(const DigitizerSample& f) {
    putHeader(f.header, out);
    for (int i = 0; i < 3; ++i) out.put(f.tip_mm[i]);
    out.put<std::uint8_t>(f.button ? 1 : 0);
  }
  void operator()(const PoseRecord& f) {
    putHeader(f.header, out);
    out.string(f.dst);
    out.string(f.src);
    putPose(f.dst_from_src, out);
    out.string(f.status);
    out.put(f.quality);
  }
  void operator()(const EventRecord& f) {
    putHeader(f.header, out);
    out.string(f.type);
    out.string(f.json);
  }
};

template <typename T>
void checkImage(const Image<T>& image, const char* what) {
  const size_t count = static_cast<size_t>(std::max(image.width, 0)) * std::max(image.height, 0) * std::max(image.channels, 0);
  if (image.width < 0 || image.height < 0 || image.width > kMaxImageSide || image.height > kMaxImageSide ||
      image.channels < 1 || image.channels > kMaxChannels || image.data.size() != count ||
      count * sizeof(T) > kMaxImageBytes)
    throw InvalidInput(std::string("recording: ") + what + " image " + std::to_string(image.width) + "x" +
                       std::to_string(image.height) + "x" + std::to_string(image.channels) + " with " +
                       std::to_string(image.data.size()) + " values is not recordable");
}

void checkName(const std::string& s, size_t limit, const char* what) {
  if (s.size() > limit)
    throw InvalidInput(std::string("recording: ") + what + " is " + std::to_string(s.size()) + " bytes (at most " +
                       std::to_string(limit) + ")");
}

struct Checker {
  void operator()(const TofFrame& f) const {
    checkName(f.sensor.name, kMaxName, "ToF sensor name");
    if (!f.unprojection) throw InvalidInput("recording: a ToF frame needs its unprojection map");
    checkImage(f.unprojection->u, "ToF u map");
    checkImage(f.unprojection->v, "ToF v map");
    checkImage(f.reflectivity, "ToF reflectivity");
    checkImage(f.depth_mm, "ToF depth");
  }
  void operator()(const StereoIrFrame& f) const {
    checkImage(f.left, "stereo left");
    checkImage(f.right, "stereo right");
  }
  void operator()(const DepthFrame& f) const { checkImage(f.depth_mm, "depth"); }
  void operator()(const ColorFrame& f) const { checkImage(f.rgb, "colour"); }
  void operator()(const RobotState& f) const {
    if (f.joint_positions_rad.size() > kMaxJoints) throw InvalidInput("recording: more than 64 robot joints");
  }
  void operator()(const DigitizerSample&) const {}
  void operator()(const PoseRecord& f) const {
    checkName(f.dst, kMaxName, "pose dst");
    checkName(f.src, kMaxName, "pose src");
    checkName(f.status, kMaxName, "pose status");
  }
  void operator()(const EventRecord& f) const {
    checkName(f.type, kMaxName, "event type");
    checkName(f.json, kMaxJson, "event JSON");
  }
};

}  // namespace

void checkEncodable(const sensors::Frame& frame) { std::visit(Checker{}, frame); }

void encodeFrame(const sensors::Frame& frame, bool include_map, const StreamCoding& coding, ByteWriter& out) {
  std::visit(Encoder{out, include_map, coding}, frame);
}

sensors::Frame decodeFrame(sensors::StreamKind kind, const StreamCoding& coding, ByteReader& in,
                           std::shared_ptr<const sensors::UnprojectionMap>& stream_map) {
  switch (kind) {
    case StreamKind::tof: {
      TofFrame f;
      f.header = getHeader(in);
      f.sensor.name = in.string(kMaxName);
      f.sensor.width = in.get<std::int32_t>();
      f.sensor.height = in.get<std::int32_t>();
      f.sensor.rate_hz = in.get<double>();
      f.sensor.reflectivity_bits = in.get<std::int32_t>();
      const auto flags = in.get<std::uint8_t>();
      const auto with_map = flags & ~kDepthStepFollows;
      if (with_map > 2) throw DecodeError("bad unprojection-map flag");
      if (flags & kDepthStepFollows) {
        f.sensor.depth_step_mm = in.get<std::int32_t>();
        if (f.sensor.depth_step_mm < 2 || f.sensor.depth_step_mm > 64) throw DecodeError("depth step out of range (2-64 mm)");
      }
      if (with_map) {
        auto map = std::make_shared<UnprojectionMap>();
        map->valid_centre_col = in.get<double>();
        map->valid_centre_row = in.get<double>();
        map->valid_radius_px = in.get<double>();
        map->depth_along_ray = with_map == 2;
        map->u = coding.image == ImageCoding::delta16 ? getDelta32(in) : getImage<float>(in);
        map->v = coding.image == ImageCoding::delta16 ? getDelta32(in) : getImage<float>(in);
        stream_map = std::move(map);
      }
      if (!stream_map) throw DecodeError("ToF frame without an unprojection map earlier in its chunk");
      f.unprojection = stream_map;
      f.reflectivity = coding.image == ImageCoding::delta16 ? getDelta16(in) : getImage<std::uint16_t>(in);
      f.depth_mm = coding.image == ImageCoding::delta16 ? getDelta16(in) : getImage<std::uint16_t>(in);
      return f;
    }
    case StreamKind::stereo_ir: {
      StereoIrFrame f;
      f.header = getHeader(in);
      f.left = getImage<std::uint8_t>(in);
      f.right = getImage<std::uint8_t>(in);
      f.left_intrinsics = getIntrinsics(in);
      f.right_intrinsics = getIntrinsics(in);
      f.right_from_left = getPose(in);
      return f;
    }
    case StreamKind::depth: {
      DepthFrame f;
      f.header = getHeader(in);
      f.depth_mm = coding.image == ImageCoding::delta16 ? getDelta16(in) : getImage<std::uint16_t>(in);
      f.intrinsics = getIntrinsics(in);
      return f;
    }
    case StreamKind::color: {
      ColorFrame f;
      f.header = getHeader(in);
      f.rgb = coding.image == ImageCoding::jpeg ? getJpeg(in) : getImage<std::uint8_t>(in);
      f.intrinsics = getIntrinsics(in);
      return f;
    }
    case StreamKind::robot: {
      RobotState f;
      f.header = getHeader(in);
      const auto joints = in.get<std::uint32_t>();
      if (joints > kMaxJoints) throw DecodeError("robot state with " + std::to_string(joints) + " joints");
      f.joint_positions_rad.resize(joints);
      for (double& q : f.joint_positions_rad) q = in.get<double>();
      f.base_from_ee = getPose(in);
      return f;
    }
    case StreamKind::digitizer: {
      DigitizerSample f;
      f.header = getHeader(in);
      for (int i = 0; i < 3; ++i) f.tip_mm[i] = in.get<double>();
      f.button = in.get<std::uint8_t>() != 0;
      return f;
    }
    case StreamKind::pose: {
      PoseRecord f;
      f.header = getHeader(in);
      f.dst = in.string(kMaxName);
      f.src = in.string(kMaxName);
      f.dst_from_src = getPose(in);
      f.status = in.string(kMaxName);
      f.quality = in.get<double>();
      return f;
    }
    case StreamKind::event: {
      EventRecord f;
      f.header = getHeader(in);
      f.type = in.string(kMaxName);
      f.json = in.string(kMaxJson);
      return f;
    }
  }
  throw DecodeError("unknown stream kind " + std::to_string(static_cast<int>(kind)));
}

}  // namespace hipnav::session::detail
