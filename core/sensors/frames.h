// Sensor frames and the workstation's own output records: what sources publish, recordings store and trackers read.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <variant>
#include <vector>

#include "geometry/rigid3.h"
#include "sensors/image.h"

namespace hipnav::sensors {

// Every frame carries both clocks and a per-stream sequence number (gaps mean dropped frames).
struct FrameHeader {
  std::uint64_t sequence = 0;
  std::int64_t device_time_ns = 0;  // the device's own clock (its epoch is the device's)
  std::int64_t host_time_ns = 0;    // the workstation's steady clock when the frame arrived
  bool operator==(const FrameHeader&) const = default;
};

// Pinhole camera with Brown-Conrady distortion (OpenCV's k1 k2 p1 p2 k3 order); pixels, principal point in pixels.
struct PinholeIntrinsics {
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  std::array<double, 5> distortion{};  // k1, k2, p1, p2, k3
  bool operator==(const PinholeIntrinsics&) const = default;
};

// Per-pixel unprojection of a ToF sensor (HoloLens research mode): pixel (row i, col j) with depth Z along the
// optical axis is at Z * [u(i,j), v(i,j), 1] in the sensor frame. A sensor whose depth is the distance along the
// pixel's ray instead (the HoloLens 2 AHAT as hl2ss streams it) has depth_along_ray set: Z = depth / |[u, v, 1]|.
// Only pixels inside the valid circle are measured.
struct UnprojectionMap {
  ImageF32 u;
  ImageF32 v;
  double valid_centre_col = 0;  // pixels
  double valid_centre_row = 0;
  double valid_radius_px = 0;
  bool depth_along_ray = false;
  bool isValidPixel(int row, int col) const {
    const double dr = row - valid_centre_row, dc = col - valid_centre_col;
    return dr * dr + dc * dc <= valid_radius_px * valid_radius_px;
  }
  // A pixel's depth value as Z along the optical axis, and the point it measures (sensor frame, mm).
  double axialDepth(int row, int col, double depth) const {
    if (!depth_along_ray) return depth;
    const double a = u.at(row, col), b = v.at(row, col);
    return depth / std::sqrt(a * a + b * b + 1);
  }
  Eigen::Vector3d point(int row, int col, double depth) const {
    return axialDepth(row, col, depth) * Eigen::Vector3d(u.at(row, col), v.at(row, col), 1.0);
  }
  bool operator==(const UnprojectionMap&) const = default;
};

// The ToF sensors we model (HoloLens research mode).
struct TofSensorModel {
  std::string name;
  int width = 0;
  int height = 0;
  double rate_hz = 0;
  int reflectivity_bits = 8;  // 8: HoloLens 1 reflectivity; 16: HoloLens 2 AHAT active brightness
  // The depth's resolution: 1 (a depth in whole mm, rounded), or the step of a coarser coding whose values are each
  // step's low end (the AHAT's H.26x profile: 4 mm, the true depth in [d, d + 4)). Consumers take the step's middle
  // and its spread (step^2 - 1) / 12.
  int depth_step_mm = 1;
  bool operator==(const TofSensorModel&) const = default;
};
TofSensorModel hololens1ShortThrow();  // 448 x 450, 30 Hz (the depth stream may drop to 23 Hz), 8-bit
TofSensorModel hololens2Ahat();        // 512 x 512, 45 Hz, 16-bit active brightness
// An unprojection map of an ideal pinhole with the given intrinsics and a central valid circle.
UnprojectionMap pinholeUnprojectionMap(const PinholeIntrinsics& intrinsics, double valid_radius_px);
// The distance from the image centre of the farthest pixel centre within `radius_px` of it: a valid circle of that
// radius holds the same pixels and is what a device's per-pixel validity reproduces exactly (hl2ss's AHAT).
double farthestPixelWithin(int width, int height, double radius_px);

struct TofFrame {
  FrameHeader header;
  TofSensorModel sensor;
  ImageU16 reflectivity;  // values in [0, 2^reflectivity_bits)
  ImageU16 depth_mm;      // 0 = no measurement
  std::shared_ptr<const UnprojectionMap> unprojection;  // constant per sensor: shared, recorded once per stream
};

struct StereoIrFrame {
  FrameHeader header;
  ImageU8 left;
  ImageU8 right;
  PinholeIntrinsics left_intrinsics;
  PinholeIntrinsics right_intrinsics;
  geometry::Rigid3 right_from_left;
};

// Depth camera on the robot flange (Xtion Pro Live-like): uint16 mm, 0 = no data.
struct DepthFrame {
  FrameHeader header;
  ImageU16 depth_mm;
  PinholeIntrinsics intrinsics;
};

// Organized cloud of a depth frame: one point per pixel (mm, camera frame), NaN where depth is 0.
// Ignores lens distortion (depth images are delivered undistorted by the devices we model).
std::vector<Eigen::Vector3f> organizedCloud(const DepthFrame& frame);

struct ColorFrame {
  FrameHeader header;
  ImageU8 rgb;  // 3 channels, R G B
  PinholeIntrinsics intrinsics;
};

struct RobotState {
  FrameHeader header;
  std::vector<double> joint_positions_rad;
  geometry::Rigid3 base_from_ee;
};

struct DigitizerSample {
  FrameHeader header;
  Eigen::Vector3d tip_mm = Eigen::Vector3d::Zero();  // digitizer base frame
  bool button = false;                               // pressed = the point was taken
};

// A pose produced by the workstation (tracker results): dst_from_src with its status and quality.
struct PoseRecord {
  FrameHeader header;
  std::string dst;
  std::string src;
  geometry::Rigid3 dst_from_src;
  std::string status;  // ok, lost, out_of_view, bad_fit, stale, ...
  double quality = 0;  // RMS fit error (mm) or fitness, per tracker
};

// Guidance states, operator commands and other workstation events: a type and a JSON payload.
struct EventRecord {
  FrameHeader header;
  std::string type;  // e.g. "guidance", "command"
  std::string json;
};

using Frame = std::variant<TofFrame, StereoIrFrame, DepthFrame, ColorFrame, RobotState, DigitizerSample, PoseRecord,
                           EventRecord>;
using FramePtr = std::shared_ptr<const Frame>;

enum class StreamKind : std::uint8_t { tof = 0, stereo_ir, depth, color, robot, digitizer, pose, event };
constexpr int kStreamKindCount = 8;
const char* streamKindName(StreamKind kind);
StreamKind streamKindOf(const Frame& frame);
const FrameHeader& headerOf(const Frame& frame);
FrameHeader& headerOf(Frame& frame);

}  // namespace hipnav::sensors
