// How a stream's images are stored in a recording (format version 2, docs/recording-format.md): raw rows; uint16
// images (depth, ToF) as zigzagged row deltas split into byte planes, lossless, which zstd packs tighter and faster
// than raw rows; colour images as JPEG (lossy, the quality in the stream's declaration). Private to core/session.
#pragma once

#include <optional>
#include <string>

#include "sensors/image.h"
#include "session/byte_io.h"
#include "session/recording.h"

namespace hipnav::session::detail {

using session::ImageCoding;
using session::StreamCoding;

// Width, height, channels (int32 each), then every pixel's difference from its left neighbour in its channel (a
// row's first from the one above, the very first from 0), modulo 2^16 and zigzagged (0, -1, 1, -2 -> 0, 1, 2, 3),
// as all low bytes and then all high bytes.
void putDelta16(const sensors::ImageU16& image, ByteWriter& out);
// The same for float images (a ToF stream's unprojection map): each value's bits as a uint32, four byte planes.
void putDelta32(const sensors::ImageF32& image, ByteWriter& out);
// Width, height, channels, then the JPEG's length (uint32) and its bytes (baseline, from libjpeg-turbo through
// OpenCV); 1 or 3 channels (R, G, B).
void putJpeg(const sensors::ImageU8& image, int quality, ByteWriter& out);
// Throw DecodeError: sizes out of range (as raw images: sides <= 8192, <= 32 MiB), data cut short, a JPEG that
// does not decode to the stated size.
sensors::ImageU16 getDelta16(ByteReader& in);
sensors::ImageF32 getDelta32(ByteReader& in);
sensors::ImageU8 getJpeg(ByteReader& in);

// The limits every stored image keeps (shared with the raw rows of frame_codec.cpp).
constexpr int kMaxImageSide = 8192;
constexpr int kMaxChannels = 4;
constexpr size_t kMaxImageBytes = 32u << 20;
constexpr std::uint32_t kMaxJpegBytes = 32u << 20;

}  // namespace hipnav::session::detail
