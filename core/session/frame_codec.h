// Binary encoding of every frame type in the recording format (version 1). Private to core/session.
#pragma once

#include <memory>

#include "sensors/frames.h"
#include "session/byte_io.h"
#include "session/image_coding.h"

namespace hipnav::session::detail {

// Encodes the frame's body with its stream's image coding (raw, delta16 for uint16 images, jpeg for colour). For ToF
// frames the unprojection map is written only when `include_map` is true (the first ToF record of a stream in each
// chunk, so every chunk decodes on its own).
void encodeFrame(const sensors::Frame& frame, bool include_map, const StreamCoding& coding, ByteWriter& out);

// Throws InvalidInput if the frame breaks a limit the decoder enforces (so a recording never holds a record its
// own reader refuses): image sides <= 8192, 1..4 channels, pixel count matching, <= 32 MiB per image; names
// <= 256 bytes, event JSON <= 1 MiB, <= 64 robot joints; ToF frames carry their unprojection map.
void checkEncodable(const sensors::Frame& frame);

// Decodes a body of the given kind. `stream_map` is the stream's current unprojection map: replaced when the
// record carries one, required when it does not. Throws DecodeError on truncated or inconsistent data.
sensors::Frame decodeFrame(sensors::StreamKind kind, const StreamCoding& coding, ByteReader& in,
                           std::shared_ptr<const sensors::UnprojectionMap>& stream_map);

}  // namespace hipnav::session::detail
