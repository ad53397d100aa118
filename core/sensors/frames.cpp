// Sensor presets, unprojection maps, depth back-projection and frame helpers.
#include "sensors/frames.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace hipnav::sensors {

TofSensorModel hololens1ShortThrow() { return {"hololens1-short-throw", 448, 450, 30.0, 8}; }
TofSensorModel hololens2Ahat() { return {"hololens2-ahat", 512, 512, 45.0, 16}; }

UnprojectionMap pinholeUnprojectionMap(const PinholeIntrinsics& k, double valid_radius_px) {
  UnprojectionMap map;
  map.u = ImageF32(k.width, k.height);
  map.v = ImageF32(k.width, k.height);
  for (int row = 0; row < k.height; ++row)
    for (int col = 0; col < k.width; ++col) {
      map.u.at(row, col) = static_cast<float>((col - k.cx) / k.fx);
      map.v.at(row, col) = static_cast<float>((row - k.cy) / k.fy);
    }
  map.valid_centre_col = k.cx;
  map.valid_centre_row = k.cy;
  map.valid_radius_px = valid_radius_px;
  return map;
}

std::vector<Eigen::Vector3f> organizedCloud(const DepthFrame& frame) {
  const PinholeIntrinsics& k = frame.intrinsics;
  const ImageU16& depth = frame.depth_mm;
  std::vector<Eigen::Vector3f> cloud(depth.pixelCount());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  // Same arithmetic as PCL's OpenNI grabber: X = (u - cx) * Z / fx, in float.
  const float inv_fx = static_cast<float>(1.0 / k.fx), inv_fy = static_cast<float>(1.0 / k.fy);
  const auto cx = static_cast<float>(k.cx), cy = static_cast<float>(k.cy);
  for (int row = 0; row < depth.height; ++row)
    for (int col = 0; col < depth.width; ++col) {
      const std::uint16_t d = depth.at(row, col);
      Eigen::Vector3f& p = cloud[static_cast<size_t>(row) * depth.width + col];
      if (d == 0) {
        p.setConstant(nan);
        continue;
      }
      const auto z = static_cast<float>(d);
      p = {(static_cast<float>(col) - cx) * z * inv_fx, (static_cast<float>(row) - cy) * z * inv_fy, z};
    }
  return cloud;
}

const char* streamKindName(StreamKind kind) {
  switch (kind) {
    case StreamKind::tof: return "tof";
    case StreamKind::stereo_ir: return "stereo_ir";
    case StreamKind::depth: return "depth";
    case StreamKind::color: return "color";
    case StreamKind::robot: return "robot";
    case StreamKind::digitizer: return "digitizer";
    case StreamKind::pose: return "pose";
    case StreamKind::event: return "event";
  }
  return "unknown";
}

StreamKind streamKindOf(const Frame& frame) { return static_cast<StreamKind>(frame.index()); }

const FrameHeader& headerOf(const Frame& frame) {
  return std::visit([](const auto& f) -> const FrameHeader& { return f.header; }, frame);
}

FrameHeader& headerOf(Frame& frame) {
  return std::visit([](auto& f) -> FrameHeader& { return f.header; }, frame);
}

double farthestPixelWithin(int width, int height, double radius_px) {
  double best = 0;
  for (int row = 0; row < height; ++row)
    for (int col = 0; col < width; ++col) {
      const double d = std::hypot(row - (height - 1) / 2.0, col - (width - 1) / 2.0);
      if (d <= radius_px) best = std::max(best, d);
    }
  return best;
}

}  // namespace hipnav::sensors
