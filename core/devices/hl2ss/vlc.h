// The HoloLens 2 visible-light (VLC) grey cameras as hl2ss streams them (ports 3800-3803): 640 x 480 u8, sideways
// as mounted (the front pair looks forward with the left one turned clockwise and the right one anticlockwise),
// then 24 bytes of metadata; and their calibration reply. The stereo pair the IR tracker uses is the front two,
// turned upright (hl2ss viewer/hl2ss_3dcv.py rm_vlc_rotate_*: image, intrinsics and extrinsics together).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "devices/hl2ss/video_codec.h"
#include "devices/hl2ss/wire.h"
#include "sensors/frames.h"
#include "sensors/image.h"

namespace hipnav::devices::hl2ss {

constexpr int kVlcWidth = 640, kVlcHeight = 480;
constexpr std::size_t kVlcPixels = static_cast<std::size_t>(kVlcWidth) * kVlcHeight;

struct VlcFrame {
  sensors::ImageU8 image;      // as sent: 640 wide, 480 high
  std::uint64_t sensor_ticks = 0;
  std::uint64_t exposure = 0;  // 100 ns
  std::uint32_t gain = 0;
};
// Raw profile: the image then sensor ticks u64, exposure u64, gain u32, reserved u32. Throws InvalidInput otherwise.
VlcFrame decodeVlcRawPayload(std::span<const std::uint8_t> payload);
std::vector<std::uint8_t> encodeVlcRawPayload(const VlcFrame& frame);
// H.264/H.265 profiles: the access unit then the same 24 bytes; the image is the picture's luma. nullopt while the
// decoder has no picture to show (video_codec.h); throws InvalidInput for a payload or unit that is wrong.
std::optional<VlcFrame> decodeVlcCodedPayload(std::span<const std::uint8_t> payload, VideoDecoder& decoder);
std::vector<std::uint8_t> encodeVlcCodedPayload(const VlcFrame& frame, VideoEncoder& encoder);

// Calibration (mode 2): uv2x, uv2y (640 x 480 f32 each), extrinsics (rig to camera, float4x4 row-vector, m), mapx,
// mapy, K (fx, fy, cx, cy of the undistorted virtual pinhole).
struct VlcCalibration {
  std::vector<float> uv2x, uv2y;
  std::array<float, 16> extrinsics{};
  std::vector<float> mapx, mapy;
  std::array<float, 4> intrinsics{};
};
constexpr std::size_t kVlcCalibrationFloats = 4 * kVlcPixels + 16 + 4;
VlcCalibration decodeVlcCalibration(std::span<const std::uint8_t> reply);
std::vector<std::uint8_t> encodeVlcCalibration(const VlcCalibration& calibration);

// The quarter turn that makes a camera's image upright: clockwise for left-front and right-right, anticlockwise for
// left-left and right-front. Throws InvalidInput for a port that is not a VLC camera's.
enum class QuarterTurn { clockwise, anticlockwise };
QuarterTurn uprightTurn(Port camera);
sensors::ImageU8 turnImage(const sensors::ImageU8& image, QuarterTurn turn);
// The pinhole of the turned image (480 wide, 640 high) from the sent one's, and the turned camera's frame:
// turned_from_camera (its x is the old -y for a clockwise turn, +y anticlockwise).
sensors::PinholeIntrinsics turnIntrinsics(const sensors::PinholeIntrinsics& sent, QuarterTurn turn);
geometry::Rigid3 turnedFromCamera(QuarterTurn turn);
QuarterTurn opposite(QuarterTurn turn);

// A front camera as the IR tracker takes it: K of the calibration's virtual pinhole turned upright (480 x 640),
// the upright camera's pose against the rig, and the maps that undistort the sent image to K first (hl2ss
// viewer/hl2ss_3dcv.py rm_vlc_undistort then rm_vlc_rotate_*). Throws InvalidInput for a calibration whose maps
// are not finite or point far outside the image.
struct VlcUprightCamera {
  Port port = Port::vlc_left_front;
  sensors::PinholeIntrinsics intrinsics;  // upright
  geometry::Rigid3 camera_from_rig;       // the upright camera's, mm
  bool undistort = false;                 // the maps are not the identity
  std::vector<float> mapx, mapy;          // kept when undistort: K's pixel (row, col) is the sent (mapy, mapx)
};
VlcUprightCamera uprightCamera(const VlcCalibration& calibration, Port camera);
// A sent image (640 x 480) as the tracker takes it: remapped to K (bilinear) when the maps say so, turned upright.
sensors::ImageU8 uprightImage(const sensors::ImageU8& sent, const VlcUprightCamera& camera);

// The other way (the emulator): what a headset sends for an upright pinhole camera (480 x 640) at upright_from_rig
// (mm): K and uv2x/uv2y of that pinhole turned sideways, the maps the identity, the extrinsics of the sideways
// camera; and its image as sent. Throws InvalidInput for a pinhole that is not 480 x 640 or has distortion.
VlcCalibration vlcCalibrationOf(const sensors::PinholeIntrinsics& upright, const geometry::Rigid3& upright_from_rig, Port camera);
sensors::ImageU8 sidewaysImage(const sensors::ImageU8& upright, Port camera);

}  // namespace hipnav::devices::hl2ss
