// The HoloLens 2 AHAT (articulated hand tracking) depth sensor as hl2ss streams it (port 3804): the payload of its
// packets and its calibration reply. 512 x 512 pixels; depth in mm along each pixel's ray (not along the optical
// axis), 0 where there is none (the server zeroes values >= 4090); 16-bit active brightness.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "devices/hl2ss/video_codec.h"
#include "devices/hl2ss/wire.h"
#include "sensors/frames.h"
#include "sensors/image.h"

namespace hipnav::devices::hl2ss {

constexpr int kAhatWidth = 512, kAhatHeight = 512;
constexpr std::size_t kAhatPixels = static_cast<std::size_t>(kAhatWidth) * kAhatHeight;
constexpr std::uint16_t kAhatInvalidDepth = 4090;  // and above: the server sends 0

struct AhatFrame {
  sensors::ImageU16 depth_mm;           // along the ray
  sensors::ImageU16 active_brightness;
  std::uint64_t sensor_ticks = 0;       // the sensor's own timestamp (100 ns)
  int depth_step_mm = 1;                // 4 for the H.26x profile (sensors::TofSensorModel::depth_step_mm)
};

// The payload (after the packet header): u32 size_z, u32 size_ab, the depth data, the AB data, u64 sensor ticks.
// Profile "same" + raw: size_z 0 and the AB data the depth image then the AB image, u16 each, row-major. Throws
// InvalidInput naming the field for any other layout or size (the H.26x and Zdepth profiles are decoded elsewhere).
AhatFrame decodeAhatRawPayload(std::span<const std::uint8_t> payload);
// The server's encoding of the same (depth >= 4090 sent as 0).
std::vector<std::uint8_t> encodeAhatRawPayload(const AhatFrame& frame);

// Profile "same" + H.264/H.265: one 4:2:0 picture carries both images (encoder_rm_zht.cpp:69-103; py:1140-1174).
// Luma = depth >> 2 (so depth arrives in 4 mm steps, 0..1020 mm), chroma = sqrt(AB) of the even pixels in raster
// order, NV12-interleaved: U of AB columns 4k (standing for 4k and 4k+1), V of 4k+2 (for 4k+2 and 4k+3). The AB
// image thus arrives at half the horizontal resolution, as squares of 8-bit values, and both through the codec's
// loss. The server takes sqrt in half precision; here in single (a difference of at most one grey level).
Yuv420Image ahatPictureOf(const AhatFrame& frame);
AhatFrame ahatFrameOfPicture(const Yuv420Image& picture, std::uint64_t sensor_ticks);
// The H.26x payload: u32 size_z (0), u32 size_ab, the access unit, u64 sensor ticks. The unit's bytes are not
// copied out; they stay a view into `payload`. Throws InvalidInput naming the field.
struct AhatCodedPayload {
  std::span<const std::uint8_t> access_unit;
  std::uint64_t sensor_ticks = 0;
};
AhatCodedPayload splitAhatCodedPayload(std::span<const std::uint8_t> payload);
std::vector<std::uint8_t> encodeAhatCodedPayload(std::span<const std::uint8_t> access_unit, std::uint64_t sensor_ticks);

// The calibration reply (mode 2): 1,048,598 f32. uv2x, uv2y: each pixel's point on the camera's unit plane (0 where
// the device has none); extrinsics: rig to camera, a float4x4 in the row-vector convention, metres; scale (1000) and
// alias (1055: depth wraps beyond alias / scale metres); mapx, mapy, K: an undistorted virtual pinhole.
struct AhatCalibration {
  std::vector<float> uv2x, uv2y;        // row-major, kAhatPixels each
  std::array<float, 16> extrinsics{};   // as sent
  float scale = 1000, alias = 1055;
  std::vector<float> mapx, mapy;
  std::array<float, 4> intrinsics{};    // fx, fy, cx, cy of the virtual pinhole
};
constexpr std::size_t kAhatCalibrationFloats = 4 * kAhatPixels + 16 + 2 + 4;
AhatCalibration decodeAhatCalibration(std::span<const std::uint8_t> reply);
std::vector<std::uint8_t> encodeAhatCalibration(const AhatCalibration& calibration);
// camera_from_rig (mm) of the extrinsics, in our column-vector convention; throws InvalidInput when not rigid.
geometry::Rigid3 cameraFromRig(const AhatCalibration& calibration);

// Our unprojection map of a calibration: u = uv2x, v = uv2y, depth along the ray. The valid circle is centred on
// the image and reaches the farthest pixel nearer than any pixel without a ray (uv2x and uv2y both 0): exactly the
// pixels the device can unproject there. Throws InvalidInput when the centre itself has none.
sensors::UnprojectionMap ahatUnprojection(const AhatCalibration& calibration);
// What a server sends for a map (the emulator): uv2x, uv2y where valid and 0 outside the valid circle, mapx/mapy
// the identity and K the map's pinhole (the maps we make are pinholes); needs depth_along_ray and 512 x 512.
AhatCalibration ahatCalibrationOf(const sensors::UnprojectionMap& map, const geometry::Rigid3& camera_from_rig);

// An AHAT frame as our ToF frame (sensor model hololens2Ahat, 16-bit active brightness).
sensors::TofFrame tofFrameOf(AhatFrame frame, std::shared_ptr<const sensors::UnprojectionMap> map, const sensors::FrameHeader& header);
// The other way (the emulator): a 512 x 512 ToF frame of the AHAT model; throws InvalidInput for any other.
AhatFrame ahatFrameOf(const sensors::TofFrame& frame);

}  // namespace hipnav::devices::hl2ss
