// The HoloLens 2 photo-video (PV) colour camera as hl2ss streams it (port 3810): the raw profile's NV12 image (rows
// of (width + 63) & ~63 bytes) then 80 bytes of metadata with the frame's own focal length and principal point
// (autofocus moves them), and the frame's pose: the PV camera's to world, in the Windows camera convention (+y up,
// looking along -z). The stream needs the PV subsystem started first (startPvSubsystemRequest on the same port).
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

constexpr std::size_t kPvMetadataBytes = 80;

struct PvMetadata {
  float fx = 0, fy = 0, cx = 0, cy = 0;  // pixels
  std::uint64_t exposure_time = 0;       // 100 ns
  std::array<std::uint64_t, 2> exposure_compensation{};
  std::uint32_t lens_position = 0, focus_state = 0, iso_speed = 0, white_balance = 0;
  std::array<float, 2> iso_gains{};
  std::array<float, 3> white_balance_gains{};
  std::uint16_t width = 0, height = 0;
};

struct PvFrame {
  sensors::ImageU8 rgb;  // 3 channels, converted from NV12
  PvMetadata metadata;
};

// Bytes per row of the NV12 image the server sends.
std::size_t pvStride(int width);
// The raw payload: the NV12 image then the metadata; throws InvalidInput naming the field (a size that does not fit
// the metadata's resolution, an odd or zero resolution, a focal length that is not positive).
PvFrame decodePvRawPayload(std::span<const std::uint8_t> payload);
// The server's encoding of an RGB image (the emulator): to NV12 (BT.601, as OpenCV converts), then the metadata.
std::vector<std::uint8_t> encodePvRawPayload(const sensors::ImageU8& rgb, const PvMetadata& metadata);
// H.264/H.265 profiles: the access unit then the same metadata. nullopt while the decoder has no picture to show
// (video_codec.h); throws InvalidInput as the raw decoder does, or for a picture not of the metadata's size.
std::optional<PvFrame> decodePvCodedPayload(std::span<const std::uint8_t> payload, VideoDecoder& decoder);
std::vector<std::uint8_t> encodePvCodedPayload(const sensors::ImageU8& rgb, const PvMetadata& metadata, VideoEncoder& encoder);
// The PV calibration (mode 2: the request names the video format, the server opens the camera in it and answers
// once a frame has come; the PV subsystem must run), as stream_pv.cpp's PV_Mode2 lays it out (hl2ss 9a70fad2): the
// focal length and principal point (pixels), Windows' CameraIntrinsics radial (k1 k2 k3) and tangential (p1 p2)
// distortion (the Brown-Conrady model OpenCV uses, on the image as sent), the undistorted projection and the
// extrinsics (4 x 4, row vectors), and the Media Foundation pinhole intrinsics and extrinsics (position, then a
// quaternion) they come from. 52 float32. The per-frame metadata has the focal length and principal point only:
// the distortion comes from here.
struct PvCalibration {
  std::array<float, 2> focal_length{}, principal_point{};
  std::array<float, 3> radial{};
  std::array<float, 2> tangential{};
  std::array<float, 16> projection{}, extrinsics{};
  std::array<float, 4> intrinsics_mf{};
  std::array<float, 7> extrinsics_mf{};
  bool operator==(const PvCalibration&) const = default;
};
constexpr std::size_t kPvCalibrationFloats = 52;
// Throws InvalidInput naming the field: a reply not of 208 bytes, a value not finite, a focal length not positive.
PvCalibration decodePvCalibration(std::span<const std::uint8_t> reply);
std::vector<std::uint8_t> encodePvCalibration(const PvCalibration& calibration);
// Its distortion in our order (k1 k2 p1 p2 k3).
std::array<double, 5> pvDistortionOf(const PvCalibration& calibration);
// The emulator's: the pinhole and its distortion, its projection, a camera at the Media Foundation origin.
PvCalibration pvCalibrationOf(const sensors::PinholeIntrinsics& intrinsics);

// Our colour frame of a PV frame: the image, the pinhole of its metadata, and the distortion of the PV calibration
// (none until it came).
sensors::ColorFrame colorFrameOf(PvFrame frame, const sensors::FrameHeader& header, const std::array<double, 5>& distortion = {});
PvMetadata pvMetadataOf(const sensors::PinholeIntrinsics& intrinsics);  // the emulator's

// The PV frame pose: world_from_pv in our camera convention (+y down, looking along +z), from the Windows camera's
// pose as sent (hl2ss viewer/hl2ss_3dcv.py pv_fix_calibration: the camera frame flipped about x). Nothing for an
// all-zero pose; throws InvalidInput as worldFromRig does.
std::optional<geometry::Rigid3> worldFromPv(const std::array<float, 16>& pose);
geometry::Rigid3 windowsCameraFromCamera();  // the flip about x (its own inverse)

// Starting the PV subsystem (mode 3 with the start bit, then the capture options: mixed-reality capture off,
// hl2ss's sample defaults otherwise; hl2ss viewer/hl2ss.py start_subsystem_pv), and stopping it.
constexpr std::uint8_t kPvStartSubsystem = 0x04 | 3, kPvStopSubsystem = 0x08 | 3;
constexpr std::size_t kPvSubsystemOptionsBytes = 27;
std::vector<std::uint8_t> startPvSubsystemRequest();

}  // namespace hipnav::devices::hl2ss
