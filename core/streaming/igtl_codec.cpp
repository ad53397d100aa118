// OpenIGTLink packing and reading with libOpenIGTLink's message classes; the header's size fields are checked
// on the raw bytes first (libOpenIGTLink 1.11 keeps the 64-bit body size in an int).
#include "streaming/igtl_codec.h"

#include "base/error.h"

#include <igtlMessageHeader.h>
#include <igtlPolyDataMessage.h>
#include <igtlStatusMessage.h>
#include <igtlStringMessage.h>
#include <igtlTimeStamp.h>
#include <igtlTrackingDataMessage.h>
#include <igtlTransformMessage.h>
#include <igtl_util.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>

namespace hipnav::streaming {
namespace {

constexpr std::uint16_t kMibUsAscii = 3;

void setStamp(igtl::MessageBase* message, double timestamp_s) {
  igtl::TimeStamp::Pointer ts = igtl::TimeStamp::New();
  ts->SetTime(std::max(0.0, timestamp_s));
  message->SetTimeStamp(ts);
}

std::atomic<std::uint32_t> next_message_id{1};  // protocol 3's message ids, unique in the process

// One packed message into `out`, framed as asked: in protocol 3 with its metadata, the node name Slicer gives it
// first (vtkMRMLIGTLConnectorNode's MRMLNodeName).
void append(Bytes& out, igtl::MessageBase* message, IgtlFraming framing, IgtlMetadata metadata = {}) {
  message->Pack();
  const std::span<const std::uint8_t> packed(static_cast<const std::uint8_t*>(message->GetPackPointer()),
                                             static_cast<std::size_t>(message->GetPackSize()));
  if (framing == IgtlFraming::v1) {
    out.insert(out.end(), packed.begin(), packed.end());
    return;
  }
  metadata.insert(metadata.begin(), {"MRMLNodeName", message->GetDeviceName()});
  const Bytes framed = reframeAsVersion3(packed, next_message_id++, metadata);
  out.insert(out.end(), framed.begin(), framed.end());
}

void toIgtl(const geometry::Rigid3& pose, igtl::Matrix4x4& m) {
  const Eigen::Matrix4d a = pose.matrix();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m[r][c] = static_cast<float>(a(r, c));
}

Eigen::Matrix4d fromIgtl(const igtl::Matrix4x4& m) {
  Eigen::Matrix4d a;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) a(r, c) = m[r][c];
  return a;
}

std::uint64_t bigEndian(const std::uint8_t* p, int bytes) {
  std::uint64_t v = 0;
  for (int i = 0; i < bytes; ++i) v = (v << 8) | p[i];
  return v;
}

void putBigEndian(std::uint8_t* p, std::uint64_t v, int bytes) {
  for (int i = bytes - 1; i >= 0; --i) {
    p[i] = static_cast<std::uint8_t>(v & 0xff);
    v >>= 8;
  }
}

// A header field of printable ASCII, NUL-padded; the name without the padding, or nullopt.
std::optional<std::string> headerText(const std::uint8_t* p, std::size_t size, bool allow_empty) {
  std::size_t n = 0;
  while (n < size && p[n] != 0) {
    if (p[n] < 0x20 || p[n] > 0x7e) return std::nullopt;
    ++n;
  }
  if (n == 0 && !allow_empty) return std::nullopt;
  return std::string(reinterpret_cast<const char*>(p), n);
}

struct Poses {
  const char* name;
  const std::optional<geometry::Rigid3>* pose;
};


// A rejected message: skipped, the stream stays in step.
ReadResult& rejected(ReadResult& r, const std::string& why) {
  r.status = ReadStatus::rejected;
  r.error = r.message.type + " '" + r.message.device_name + "': " + why;
  return r;
}

// Protocol 3 (header version 2): the extended header (its size, the metadata header's and the metadata's, the
// message id), then the content, then the metadata header (a count, then key size, value encoding and value size
// per pair) and the pairs (igtlMessageBase.cxx, OpenIGTLink 94244fe). The content, or nothing with `why`.
std::optional<std::span<const std::uint8_t>> unframeVersion3(std::span<const std::uint8_t> body, IgtlMessage& message, std::string& why) {
  if (body.size() < kIgtlExtendedHeaderBytes) {
    why = "a protocol 3 body of " + std::to_string(body.size()) + " bytes has no room for its 12-byte extended header";
    return std::nullopt;
  }
  const std::uint64_t ext = bigEndian(body.data(), 2), meta_header = bigEndian(body.data() + 2, 2), meta = bigEndian(body.data() + 4, 4);
  message.message_id = static_cast<std::uint32_t>(bigEndian(body.data() + 8, 4));
  if (ext < kIgtlExtendedHeaderBytes || ext + meta_header + meta > body.size()) {
    why = "extended header of " + std::to_string(ext) + " bytes with metadata of " + std::to_string(meta_header) + " + " +
          std::to_string(meta) + " bytes does not fit the " + std::to_string(body.size()) + "-byte body";
    return std::nullopt;
  }
  const std::size_t content_end = body.size() - static_cast<std::size_t>(meta_header + meta);
  if (meta_header > 0) {
    const std::uint8_t* mh = body.data() + content_end;
    const std::uint64_t count = meta_header >= 2 ? bigEndian(mh, 2) : 0;
    if (meta_header != 2 + 8 * count) {
      why = "metadata header of " + std::to_string(meta_header) + " bytes for " + std::to_string(count) + " pairs";
      return std::nullopt;
    }
    const std::uint8_t* pairs = mh + meta_header;
    std::uint64_t at = 0;
    for (std::uint64_t i = 0; i < count; ++i) {
      const std::uint64_t key = bigEndian(mh + 2 + 8 * i, 2), value = bigEndian(mh + 2 + 8 * i + 4, 4);
      if (at + key + value > meta) {
        why = "metadata pair " + std::to_string(i) + " runs past the metadata";
        return std::nullopt;
      }
      const std::optional<std::string> k = headerText(pairs + at, static_cast<std::size_t>(key), false);
      if (!k || k->size() != key) {
        why = "metadata key " + std::to_string(i) + " is not printable ASCII";
        return std::nullopt;
      }
      message.metadata.emplace_back(*k, std::string(reinterpret_cast<const char*>(pairs + at + key), static_cast<std::size_t>(value)));
      at += key + value;
    }
    if (at != meta) {
      why = "metadata of " + std::to_string(meta) + " bytes holds " + std::to_string(at) + " bytes of pairs";
      return std::nullopt;
    }
  } else if (meta > 0) {
    why = "metadata without its header";
    return std::nullopt;
  }
  return body.subspan(static_cast<std::size_t>(ext), content_end - static_cast<std::size_t>(ext));
}

// The content by its type (the header `h` gives libOpenIGTLink the rest): nothing, or why it was rejected.
std::optional<std::string> decodeContent(const std::uint8_t* h, std::span<const std::uint8_t> content, const ReaderLimits& limits,
                                         IgtlMessage& message) {
  const std::uint8_t* body = content.data();
  const std::size_t n = content.size();
  const std::string& type = message.type;
  // libOpenIGTLink 1.11 unpacks version-1 messages: the header as version 1 over the content alone.
  std::array<std::uint8_t, kIgtlHeaderBytes> v1{};
  std::memcpy(v1.data(), h, kIgtlHeaderBytes);
  v1[0] = 0;
  v1[1] = 1;
  putBigEndian(v1.data() + 42, n, 8);
  putBigEndian(v1.data() + 50, crc64(const_cast<unsigned char*>(body), n, 0ULL), 8);
  igtl::MessageHeader::Pointer header = igtl::MessageHeader::New();
  header->InitPack();
  std::memcpy(header->GetPackPointer(), v1.data(), kIgtlHeaderBytes);
  header->Unpack();
  auto unpack = [&](igtl::MessageBase* m) {
    m->SetMessageHeader(header);
    m->AllocatePack();
    if (static_cast<std::size_t>(m->GetPackBodySize()) != n) return false;
    std::memcpy(m->GetPackBodyPointer(), body, n);
    return (m->Unpack(1) & igtl::MessageHeader::UNPACK_BODY) != 0;
  };
  if (type == "STRING") {
    // encoding (2) + length (2) + text: the length must fit the body before libOpenIGTLink copies it.
    if (n < 4) return std::string("body shorter than its 4-byte STRING header");
    const std::size_t length = static_cast<std::size_t>(bigEndian(body + 2, 2));
    if (4 + length != n) return std::string("string length " + std::to_string(length) + " does not match the body");
    if (length > limits.max_string_bytes) return std::string("string of " + std::to_string(length) + " bytes is too long");
    igtl::StringMessage::Pointer string_message = igtl::StringMessage::New();
    if (!unpack(string_message)) return std::string("cannot be unpacked");
    message.text = std::string(reinterpret_cast<const char*>(body + 4), length);
    message.decoded = true;
  } else if (type == "TRANSFORM") {
    if (n != 48) return std::string("body of " + std::to_string(n) + " bytes (expected 48)");
    igtl::TransformMessage::Pointer transform_message = igtl::TransformMessage::New();
    if (!unpack(transform_message)) return std::string("cannot be unpacked");
    igtl::Matrix4x4 m;
    transform_message->GetMatrix(m);
    message.matrix = fromIgtl(m);
    message.decoded = true;
  } else if (type == "TDATA") {
    constexpr std::size_t kElement = 70;  // name 20, type 1, reserved 1, matrix 12 x float32
    if (n % kElement != 0) return std::string("body is not a whole number of 70-byte elements");
    igtl::TrackingDataMessage::Pointer tdata_message = igtl::TrackingDataMessage::New();
    if (!unpack(tdata_message)) return std::string("cannot be unpacked");
    for (int i = 0; i < tdata_message->GetNumberOfTrackingDataElements(); ++i) {
      igtl::TrackingDataElement::Pointer element;
      tdata_message->GetTrackingDataElement(i, element);
      igtl::Matrix4x4 m;
      element->GetMatrix(m);
      // The element name is a fixed 20-byte field; keep it printable.
      const std::optional<std::string> element_name =
          headerText(reinterpret_cast<const std::uint8_t*>(element->GetName()), std::strlen(element->GetName()), true);
      message.tracking.emplace_back(element_name.value_or("?"), fromIgtl(m));
    }
    message.decoded = true;
  } else if (type == "POLYDATA") {
    // Counts from the polydata header (npoints, ..., npolygons at bytes 20..23); the mesh itself is not unpacked.
    if (n < 40) return std::string("body shorter than its 40-byte POLYDATA header");
    message.polydata_points = static_cast<std::size_t>(bigEndian(body, 4));
    message.polydata_polygons = static_cast<std::size_t>(bigEndian(body + 20, 4));
    if (message.polydata_points * 12 > n) return std::string("more points than the body holds");
    if (limits.decode_meshes) {
      // The section sizes in the polydata header must fit the body before libOpenIGTLink walks them.
      // Decoded here, not by igtl::PolyDataMessage: libOpenIGTLink 1.11's PolyDataMessage::UnpackBody leaks its
      // section tables on every call (igtl_polydata_alloc_info, found by the fuzzer). The body is the one the
      // library packs (igtl_polydata.h): a 40-byte header of big-endian uint32 counts and sizes, the points as
      // big-endian float32 triples, then the vertex, line, polygon and strip cell lists (count, indices...) and
      // the attributes, which our models do not have. Its CRC was checked above.
      const std::uint64_t npoints = bigEndian(body, 4);
      std::uint64_t need = 40 + 12 * npoints;
      for (int field : {8, 16, 24, 32}) need += bigEndian(body + field, 4);
      if (bigEndian(body + 36, 4) != 0) return std::string("POLYDATA attributes are not decoded");
      if (need != n) return std::string("polydata sections do not add up to the body");
      model::TriangleMesh mesh;
      mesh.vertices.reserve(static_cast<std::size_t>(npoints));
      for (std::uint64_t i = 0; i < npoints; ++i) {
        float xyz[3];
        for (int k = 0; k < 3; ++k) {
          const auto bits = static_cast<std::uint32_t>(bigEndian(body + 40 + 12 * i + 4 * static_cast<std::uint64_t>(k), 4));
          std::memcpy(&xyz[k], &bits, 4);
        }
        mesh.vertices.emplace_back(xyz[0], xyz[1], xyz[2]);
      }
      std::uint64_t offset = 40 + 12 * npoints;
      for (int field : {4, 12, 20, 28}) {  // (count, bytes) of vertices, lines, polygons, strips
        const std::uint64_t cells = bigEndian(body + field, 4), bytes = bigEndian(body + field + 4, 4);
        std::uint64_t at = 0;
        for (std::uint64_t i = 0; i < cells; ++i) {
          if (at + 4 > bytes) return std::string("a polydata cell list is shorter than its count");
          const std::uint64_t k = bigEndian(body + offset + at, 4);
          if (at + 4 + 4 * k > bytes) return std::string("a polydata cell runs past its section");
          if (field == 20) {  // polygons, fanned into triangles
            std::vector<std::uint64_t> v(static_cast<std::size_t>(k));
            for (std::uint64_t j = 0; j < k; ++j) {
              v[j] = bigEndian(body + offset + at + 4 + 4 * j, 4);
              if (v[j] >= npoints) return std::string("a polygon indexes a point that does not exist");
            }
            for (std::size_t j = 2; j < v.size(); ++j)
              mesh.triangles.emplace_back(static_cast<int>(v[0]), static_cast<int>(v[j - 1]), static_cast<int>(v[j]));
          }
          at += 4 + 4 * k;
        }
        if (at != bytes) return std::string("a polydata cell section has bytes beyond its cells");
        offset += bytes;
      }
      message.mesh = std::move(mesh);
    }
    message.decoded = true;
  }
  return std::nullopt;
}

}  // namespace

Bytes encodeMeshMessage(const std::string& device_name, const model::TriangleMesh& mesh, double timestamp_s, IgtlFraming framing) {
  igtl::PolyDataPointArray::Pointer points = igtl::PolyDataPointArray::New();
  for (const Eigen::Vector3d& v : mesh.vertices)
    points->AddPoint(static_cast<igtlFloat32>(v.x()), static_cast<igtlFloat32>(v.y()), static_cast<igtlFloat32>(v.z()));
  igtl::PolyDataCellArray::Pointer polygons = igtl::PolyDataCellArray::New();
  for (const Eigen::Vector3i& t : mesh.triangles) {
    igtlUint32 cell[3] = {static_cast<igtlUint32>(t[0]), static_cast<igtlUint32>(t[1]), static_cast<igtlUint32>(t[2])};
    polygons->AddCell(3, cell);
  }
  igtl::PolyDataMessage::Pointer message = igtl::PolyDataMessage::New();
  message->SetDeviceName(device_name.c_str());
  message->SetPoints(points);
  message->SetPolygons(polygons);
  setStamp(message, timestamp_s);
  Bytes out;
  append(out, message, framing);
  return out;
}

namespace {
void appendString(Bytes& out, const std::string& device_name, const std::string& text, double timestamp_s, IgtlFraming framing,
                  const IgtlMetadata& metadata = {}) {
  igtl::StringMessage::Pointer message = igtl::StringMessage::New();
  message->SetDeviceName(device_name.c_str());
  message->SetEncoding(kMibUsAscii);
  message->SetString(text.c_str());
  setStamp(message, timestamp_s);
  append(out, message, framing, metadata);
}
}  // namespace

Bytes encodeStringMessage(const std::string& device_name, const std::string& text, double timestamp_s, IgtlFraming framing) {
  Bytes out;
  appendString(out, device_name, text, timestamp_s, framing);
  return out;
}

Bytes encodeUpdateMessages(const StreamUpdate& update, IgtlFraming framing) {
  Bytes out;
  out.reserve(framing == IgtlFraming::v1 ? 1024 : 1536);
  const Poses poses[] = {{kFemurToAnchor, &update.anchor_from_femur},
                         {kDrillToAnchor, &update.anchor_from_drill},
                         {kArrowToAnchor, &update.anchor_from_arrow}};
  // The arrow's colours beside its pose (protocol 3), for a receiver that reads no JSON.
  const IgtlMetadata arrow_states = {{"GuidanceHead", arrowStateName(update.head)}, {"GuidanceShaft", arrowStateName(update.shaft)}};
  igtl::TrackingDataMessage::Pointer tdata = igtl::TrackingDataMessage::New();
  tdata->SetDeviceName(kTrackingName);
  setStamp(tdata, update.timestamp_s);
  IgtlMetadata element_indices;  // igtlioTrackingDataConverter names the elements by "<name>Index"
  for (const Poses& p : poses) {
    if (!p.pose->has_value()) continue;  // a lost pose is not sent, in any protocol (the headset hides it)
    igtl::Matrix4x4 m;
    toIgtl(**p.pose, m);
    igtl::TransformMessage::Pointer transform = igtl::TransformMessage::New();
    transform->SetDeviceName(p.name);
    transform->SetMatrix(m);
    setStamp(transform, update.timestamp_s);
    IgtlMetadata metadata = {{"TransformStatus", "OK"}};
    if (p.name == std::string(kArrowToAnchor)) metadata.insert(metadata.end(), arrow_states.begin(), arrow_states.end());
    append(out, transform, framing, metadata);
    igtl::TrackingDataElement::Pointer element = igtl::TrackingDataElement::New();
    element->SetName(p.name);
    element->SetType(igtl::TrackingDataElement::TYPE_6D);
    element->SetMatrix(m);
    element_indices.emplace_back(std::string(p.name) + "Index", std::to_string(tdata->GetNumberOfTrackingDataElements()));
    tdata->AddTrackingDataElement(element);
  }
  if (tdata->GetNumberOfTrackingDataElements() > 0) append(out, tdata, framing, element_indices);
  IgtlMetadata state_metadata = arrow_states;
  state_metadata.emplace_back("Stage", update.stage_name);
  appendString(out, kStateName, stateJson(update), update.timestamp_s, framing, state_metadata);
  return out;
}

Bytes reframeAsVersion3(std::span<const std::uint8_t> v1, std::uint32_t message_id, const IgtlMetadata& metadata) {
  if (v1.size() < kIgtlHeaderBytes || bigEndian(v1.data(), 2) != 1 || bigEndian(v1.data() + 42, 8) != v1.size() - kIgtlHeaderBytes)
    throw InvalidInput("OpenIGTLink: only one whole version-1 message can be reframed for protocol 3");
  const std::size_t meta_header = 2 + 8 * metadata.size();
  std::size_t meta = 0;
  for (const auto& [key, value] : metadata) {
    if (key.empty() || key.size() > 0xffff) throw InvalidInput("OpenIGTLink metadata: a key of " + std::to_string(key.size()) + " bytes");
    meta += key.size() + value.size();
  }
  if (meta_header > 0xffff || meta > 0xffffffffu) throw InvalidInput("OpenIGTLink metadata: too many or too long pairs");
  const std::span<const std::uint8_t> content = v1.subspan(kIgtlHeaderBytes);
  const std::size_t body = kIgtlExtendedHeaderBytes + content.size() + meta_header + meta;
  Bytes out(kIgtlHeaderBytes + body);
  std::uint8_t* p = out.data();
  std::memcpy(p, v1.data(), kIgtlHeaderBytes);
  putBigEndian(p, 2, 2);            // header version 2
  putBigEndian(p + 42, body, 8);    // the extended header, the content and the metadata
  std::uint8_t* b = p + kIgtlHeaderBytes;
  putBigEndian(b, kIgtlExtendedHeaderBytes, 2);
  putBigEndian(b + 2, meta_header, 2);
  putBigEndian(b + 4, meta, 4);
  putBigEndian(b + 8, message_id, 4);
  std::memcpy(b + kIgtlExtendedHeaderBytes, content.data(), content.size());
  std::uint8_t* mh = b + kIgtlExtendedHeaderBytes + content.size();
  putBigEndian(mh, metadata.size(), 2);
  std::uint8_t* pair = mh + meta_header;
  for (std::size_t i = 0; i < metadata.size(); ++i) {
    const auto& [key, value] = metadata[i];
    putBigEndian(mh + 2 + 8 * i, key.size(), 2);
    putBigEndian(mh + 2 + 8 * i + 2, kMibUsAscii, 2);
    putBigEndian(mh + 2 + 8 * i + 4, value.size(), 4);
    std::memcpy(pair, key.data(), key.size());
    std::memcpy(pair + key.size(), value.data(), value.size());
    pair += key.size() + value.size();
  }
  putBigEndian(p + 50, crc64(b, body, 0ULL), 8);
  return out;
}

std::size_t refreshCrcs(std::uint8_t* data, std::size_t size) {
  std::size_t at = 0, messages = 0;
  while (size - at >= kIgtlHeaderBytes) {
    std::uint8_t* h = data + at;
    const std::uint64_t body_size = bigEndian(h + 42, 8);
    if (body_size > size - at - kIgtlHeaderBytes) break;
    std::uint64_t crc = crc64(h + kIgtlHeaderBytes, body_size, 0ULL);
    for (int i = 7; i >= 0; --i) {
      h[50 + i] = static_cast<std::uint8_t>(crc & 0xff);
      crc >>= 8;
    }
    at += kIgtlHeaderBytes + static_cast<std::size_t>(body_size);
    ++messages;
  }
  return messages;
}

MessageReader::MessageReader(ReaderLimits limits) : limits_(limits) {}

void MessageReader::feed(const std::uint8_t* data, std::size_t size) {
  if (failed_ || size == 0) return;
  // Free what next() consumed, whether or not the buffer ends on a message boundary: the storage stays within
  // the unread part (at most one header plus max_body_bytes before next() refuses) plus this feed.
  if (start_ > 0) {
    buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(start_));
    start_ = 0;
  }
  buffer_.insert(buffer_.end(), data, data + size);
}

ReadResult MessageReader::next() {
  ReadResult result;
  if (failed_) {
    result.status = ReadStatus::fatal;
    result.error = "the connection already failed";
    return result;
  }
  if (buffered() < kIgtlHeaderBytes) return result;
  const std::uint8_t* h = buffer_.data() + start_;
  auto fail = [&](const std::string& why) {
    failed_ = true;
    buffer_.clear();
    start_ = 0;
    result.status = ReadStatus::fatal;
    result.error = why;
    return result;
  };
  // Raw checks before anything is allocated.
  const std::uint64_t version = bigEndian(h, 2);
  if (version != 1 && version != 2)
    return fail("OpenIGTLink header version " + std::to_string(version) + " (expected 1, or 2 for protocol 3)");
  const std::optional<std::string> type = headerText(h + 2, 12, false);
  if (!type) return fail("the header's type field is not printable ASCII");
  const std::optional<std::string> name = headerText(h + 14, 20, true);
  if (!name) return fail("the header's device name field is not printable ASCII");
  const std::uint64_t body_size = bigEndian(h + 42, 8);
  if (body_size > limits_.max_body_bytes)
    return fail(*type + " message of " + std::to_string(body_size) + " bytes (at most " +
                std::to_string(limits_.max_body_bytes) + " accepted)");
  const std::size_t total = kIgtlHeaderBytes + static_cast<std::size_t>(body_size);
  if (buffered() < total) return result;

  // Consumed, whatever its content: the bytes stay in the buffer (and `body` valid) until the next feed().
  const std::span<const std::uint8_t> body(h + kIgtlHeaderBytes, static_cast<std::size_t>(body_size));
  start_ += total;
  result.message.type = *type;
  result.message.device_name = *name;
  result.message.body_bytes = body.size();
  result.message.header_version = static_cast<int>(version);
  {
    const std::uint64_t sec = bigEndian(h + 34, 4), frac = bigEndian(h + 38, 4);
    result.message.timestamp_s = static_cast<double>(sec) + static_cast<double>(frac) / 4294967296.0;
  }
  // The CRC on every body (protocol 3: extended header, content and metadata), whatever its type.
  if (crc64(const_cast<unsigned char*>(body.data()), body.size(), 0ULL) != bigEndian(h + 50, 8))
    return rejected(result, "CRC mismatch");
  std::span<const std::uint8_t> content = body;
  if (version == 2) {
    std::string why;
    const std::optional<std::span<const std::uint8_t>> framed = unframeVersion3(body, result.message, why);
    if (!framed) return rejected(result, why);
    content = *framed;
  }
  if (const std::optional<std::string> why = decodeContent(h, content, limits_, result.message)) return rejected(result, *why);
  result.status = ReadStatus::message;
  return result;
}

}  // namespace hipnav::streaming
