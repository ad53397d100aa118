// The stream as OpenIGTLink messages (libOpenIGTLink does the packing, the CRC and the byte order), and a reader
// that takes OpenIGTLink messages out of a byte stream with limits: the header's sizes are checked before
// anything is allocated, the body's CRC before it is used. Both speak protocol 3's framing as well (header
// version 2: extended header, content, metadata), which Debian's libOpenIGTLink 1.11 does not: it packs and
// unpacks the content, the framing is ours (docs/streaming.md). No OpenIGTLink type appears here.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "model/mesh.h"
#include "streaming/update.h"

namespace hipnav::streaming {

using Bytes = std::vector<std::uint8_t>;

constexpr std::size_t kIgtlHeaderBytes = 58;
constexpr std::size_t kIgtlExtendedHeaderBytes = 12;  // protocol 3

// How messages are framed: header version 1 (OpenIGTLink protocols 1 and 2, what every receiver reads), or header
// version 2 (protocol 3: the extended header with a message id, the content, then metadata key-value pairs).
enum class IgtlFraming { v1, v3 };
// A protocol-3 message's metadata, in order (values written as US-ASCII, MIBenum 3).
using IgtlMetadata = std::vector<std::pair<std::string, std::string>>;
// Device names (docs/streaming.md).
inline constexpr const char* kFemurToAnchor = "FemurToAnchor";
inline constexpr const char* kDrillToAnchor = "DrillToAnchor";
inline constexpr const char* kArrowToAnchor = "ArrowToAnchor";
inline constexpr const char* kTrackingName = "Hologram";       // the TDATA message with all three
inline constexpr const char* kStateName = "GuidanceState";     // STRING: stateJson
inline constexpr const char* kReplyName = "CommandReply";      // STRING: the answer to a command
inline constexpr const char* kFemurModelName = "FemurModel";   // POLYDATA, femur frame
inline constexpr const char* kArrowModelName = "ArrowModel";   // POLYDATA, arrow frame
inline constexpr const char* kCommandName = "Command";         // STRING from the headset

// POLYDATA of a triangle mesh (float32 points in mm, one polygon per triangle).
Bytes encodeMeshMessage(const std::string& device_name, const model::TriangleMesh& mesh, double timestamp_s,
                        IgtlFraming framing = IgtlFraming::v1);
// STRING (US-ASCII/UTF-8 as MIBenum 3) with the given device name.
Bytes encodeStringMessage(const std::string& device_name, const std::string& text, double timestamp_s,
                          IgtlFraming framing = IgtlFraming::v1);
// One update: a TRANSFORM per present pose, one TDATA with the present poses, the GuidanceState STRING. In
// protocol 3 each carries its metadata (docs/streaming.md): MRMLNodeName, TransformStatus, the arrow's states.
Bytes encodeUpdateMessages(const StreamUpdate& update, IgtlFraming framing = IgtlFraming::v1);
// One whole version-1 message in protocol 3's framing: header version 2, the extended header (12 bytes,
// `message_id`), the same content, the metadata; the body size and the CRC cover all of it.
Bytes reframeAsVersion3(std::span<const std::uint8_t> v1_message, std::uint32_t message_id, const IgtlMetadata& metadata);

// Rewrites the CRC field of each whole message at the start of data (walking the headers' body sizes) to match
// its body; returns how many. For tests and the fuzzer, which corrupt bodies on purpose.
std::size_t refreshCrcs(std::uint8_t* data, std::size_t size);

// A message as read. Fields are filled by type: TRANSFORM -> matrix; TDATA -> tracking; STRING -> text;
// POLYDATA -> counts (the polydata header's, after the CRC check).
struct IgtlMessage {
  std::string type;         // "TRANSFORM", "STRING", "TDATA", "POLYDATA", "STATUS", or anything else (body skipped)
  std::string device_name;
  double timestamp_s = 0;
  std::size_t body_bytes = 0;  // the whole body (protocol 3: with the extended header and the metadata)
  int header_version = 1;      // 2: protocol 3
  std::uint32_t message_id = 0;  // protocol 3's
  IgtlMetadata metadata;         // protocol 3's, in order
  std::optional<Eigen::Matrix4d> matrix;
  std::vector<std::pair<std::string, Eigen::Matrix4d>> tracking;
  std::optional<std::string> text;
  std::size_t polydata_points = 0;
  std::size_t polydata_polygons = 0;
  std::optional<model::TriangleMesh> mesh;  // POLYDATA with decode_meshes: polygons fanned into triangles
  bool decoded = false;     // false for types this reader does not decode (their CRC is still checked)
};

struct ReaderLimits {
  std::size_t max_body_bytes = 4096;  // a larger header is refused before any allocation (the server: commands)
  std::size_t max_string_bytes = 1024;
  bool decode_meshes = false;  // POLYDATA into `mesh` (the headset viewer); otherwise only the counts
};

enum class ReadStatus {
  message,    // `message` holds the next message
  need_more,  // the buffer holds part of a message: feed more bytes
  rejected,   // one message was bad (CRC, body it cannot decode) and was skipped; the stream stays in step
  fatal,      // the header cannot be trusted (oversized, bad version, garbage type): the connection must close
};
struct ReadResult {
  ReadStatus status = ReadStatus::need_more;
  IgtlMessage message;
  std::string error;  // for rejected and fatal: what was wrong, for the log and the reply
};

// Incremental: feed() what the socket gave, then call next() until it returns need_more (or fatal).
// Never throws for bad bytes; buffers at most one header plus max_body_bytes.
class MessageReader {
 public:
  explicit MessageReader(ReaderLimits limits = {});
  void feed(const std::uint8_t* data, std::size_t size);
  ReadResult next();
  std::size_t buffered() const { return buffer_.size() - start_; }
  std::size_t storedBytes() const { return buffer_.size(); }  // including consumed bytes not yet freed

 private:
  ReaderLimits limits_;
  std::vector<std::uint8_t> buffer_;
  std::size_t start_ = 0;
  bool failed_ = false;
};

}  // namespace hipnav::streaming
