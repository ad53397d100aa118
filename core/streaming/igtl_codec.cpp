// OpenIGTLink packing and reading with libOpenIGTLink's message classes; the header's size fields are checked
// on the raw bytes first (libOpenIGTLink 1.11 keeps the 64-bit body size in an int).
#include "streaming/igtl_codec.h"

#include <igtlMessageHeader.h>
#include <igtlPolyDataMessage.h>
#include <igtlStatusMessage.h>
#include <igtlStringMessage.h>
#include <igtlTimeStamp.h>
#include <igtlTrackingDataMessage.h>
#include <igtlTransformMessage.h>
#include <igtl_util.h>

#include <algorithm>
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

void append(Bytes& out, igtl::MessageBase* message) {
  message->Pack();
  const auto* p = static_cast<const std::uint8_t*>(message->GetPackPointer());
  out.insert(out.end(), p, p + message->GetPackSize());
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

}  // namespace

Bytes encodeMeshMessage(const std::string& device_name, const model::TriangleMesh& mesh, double timestamp_s) {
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
  append(out, message);
  return out;
}

Bytes encodeStringMessage(const std::string& device_name, const std::string& text, double timestamp_s) {
  igtl::StringMessage::Pointer message = igtl::StringMessage::New();
  message->SetDeviceName(device_name.c_str());
  message->SetEncoding(kMibUsAscii);
  message->SetString(text.c_str());
  setStamp(message, timestamp_s);
  Bytes out;
  append(out, message);
  return out;
}

Bytes encodeUpdateMessages(const StreamUpdate& update) {
  Bytes out;
  out.reserve(1024);
  const Poses poses[] = {{kFemurToAnchor, &update.anchor_from_femur},
                         {kDrillToAnchor, &update.anchor_from_drill},
                         {kArrowToAnchor, &update.anchor_from_arrow}};
  igtl::TrackingDataMessage::Pointer tdata = igtl::TrackingDataMessage::New();
  tdata->SetDeviceName(kTrackingName);
  setStamp(tdata, update.timestamp_s);
  int elements = 0;
  for (const Poses& p : poses) {
    if (!p.pose->has_value()) continue;
    igtl::Matrix4x4 m;
    toIgtl(**p.pose, m);
    igtl::TransformMessage::Pointer transform = igtl::TransformMessage::New();
    transform->SetDeviceName(p.name);
    transform->SetMatrix(m);
    setStamp(transform, update.timestamp_s);
    append(out, transform);
    igtl::TrackingDataElement::Pointer element = igtl::TrackingDataElement::New();
    element->SetName(p.name);
    element->SetType(igtl::TrackingDataElement::TYPE_6D);
    element->SetMatrix(m);
    tdata->AddTrackingDataElement(element);
    ++elements;
  }
  if (elements > 0) append(out, tdata);
  const Bytes state = encodeStringMessage(kStateName, stateJson(update), update.timestamp_s);
  out.insert(out.end(), state.begin(), state.end());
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
  // Raw checks before libOpenIGTLink sees the header.
  const std::uint64_t version = bigEndian(h, 2);
  if (version == 2)
    return fail("OpenIGTLink header version 2 (extended header and metadata) is not supported: send version 1");
  if (version != 1) return fail("OpenIGTLink header version " + std::to_string(version) + " (expected 1)");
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

  const std::uint8_t* body = h + kIgtlHeaderBytes;
  const std::size_t body_bytes = static_cast<std::size_t>(body_size);
  auto consume = [&] {
    start_ += total;
    if (start_ == buffer_.size()) {
      buffer_.clear();
      start_ = 0;
    }
  };
  result.message.type = *type;
  result.message.device_name = *name;
  result.message.body_bytes = body_bytes;
  {
    const std::uint64_t sec = bigEndian(h + 34, 4), frac = bigEndian(h + 38, 4);
    result.message.timestamp_s = static_cast<double>(sec) + static_cast<double>(frac) / 4294967296.0;
  }
  // The CRC on every body, whatever its type.
  const std::uint64_t crc = bigEndian(h + 50, 8);
  if (crc64(const_cast<unsigned char*>(body), body_bytes, 0ULL) != crc) {
    consume();
    result.status = ReadStatus::rejected;
    result.error = *type + " '" + *name + "': CRC mismatch";
    return result;
  }

  igtl::MessageHeader::Pointer header = igtl::MessageHeader::New();
  header->InitPack();
  std::memcpy(header->GetPackPointer(), h, kIgtlHeaderBytes);
  header->Unpack();
  auto unpack = [&](igtl::MessageBase* message) {
    message->SetMessageHeader(header);
    message->AllocatePack();
    if (static_cast<std::size_t>(message->GetPackBodySize()) != body_bytes) return false;
    std::memcpy(message->GetPackBodyPointer(), body, body_bytes);
    return (message->Unpack(1) & igtl::MessageHeader::UNPACK_BODY) != 0;
  };
  auto reject = [&](const std::string& why) {
    consume();
    result.status = ReadStatus::rejected;
    result.error = *type + " '" + *name + "': " + why;
    return result;
  };

  if (*type == "STRING") {
    // encoding (2) + length (2) + text: the length must fit the body before libOpenIGTLink copies it.
    if (body_bytes < 4) return reject("body shorter than its 4-byte STRING header");
    const std::size_t length = static_cast<std::size_t>(bigEndian(body + 2, 2));
    if (4 + length != body_bytes) return reject("string length " + std::to_string(length) + " does not match the body");
    if (length > limits_.max_string_bytes) return reject("string of " + std::to_string(length) + " bytes is too long");
    igtl::StringMessage::Pointer message = igtl::StringMessage::New();
    if (!unpack(message)) return reject("cannot be unpacked");
    result.message.text = std::string(reinterpret_cast<const char*>(body + 4), length);
    result.message.decoded = true;
  } else if (*type == "TRANSFORM") {
    if (body_bytes != 48) return reject("body of " + std::to_string(body_bytes) + " bytes (expected 48)");
    igtl::TransformMessage::Pointer message = igtl::TransformMessage::New();
    if (!unpack(message)) return reject("cannot be unpacked");
    igtl::Matrix4x4 m;
    message->GetMatrix(m);
    result.message.matrix = fromIgtl(m);
    result.message.decoded = true;
  } else if (*type == "TDATA") {
    constexpr std::size_t kElement = 70;  // name 20, type 1, reserved 1, matrix 12 x float32
    if (body_bytes % kElement != 0) return reject("body is not a whole number of 70-byte elements");
    igtl::TrackingDataMessage::Pointer message = igtl::TrackingDataMessage::New();
    if (!unpack(message)) return reject("cannot be unpacked");
    for (int i = 0; i < message->GetNumberOfTrackingDataElements(); ++i) {
      igtl::TrackingDataElement::Pointer element;
      message->GetTrackingDataElement(i, element);
      igtl::Matrix4x4 m;
      element->GetMatrix(m);
      // The element name is a fixed 20-byte field; keep it printable.
      const std::optional<std::string> element_name =
          headerText(reinterpret_cast<const std::uint8_t*>(element->GetName()), std::strlen(element->GetName()), true);
      result.message.tracking.emplace_back(element_name.value_or("?"), fromIgtl(m));
    }
    result.message.decoded = true;
  } else if (*type == "POLYDATA") {
    // Counts from the polydata header (npoints, ..., npolygons at bytes 20..23); the mesh itself is not unpacked.
    if (body_bytes < 40) return reject("body shorter than its 40-byte POLYDATA header");
    result.message.polydata_points = static_cast<std::size_t>(bigEndian(body, 4));
    result.message.polydata_polygons = static_cast<std::size_t>(bigEndian(body + 20, 4));
    if (result.message.polydata_points * 12 > body_bytes) return reject("more points than the body holds");
    if (limits_.decode_meshes) {
      // The section sizes in the polydata header must fit the body before libOpenIGTLink walks them.
      // Decoded here, not by igtl::PolyDataMessage: libOpenIGTLink 1.11's PolyDataMessage::UnpackBody leaks its
      // section tables on every call (igtl_polydata_alloc_info, found by the fuzzer). The body is the one the
      // library packs (igtl_polydata.h): a 40-byte header of big-endian uint32 counts and sizes, the points as
      // big-endian float32 triples, then the vertex, line, polygon and strip cell lists (count, indices...) and
      // the attributes, which our models do not have. Its CRC was checked above.
      const std::uint64_t npoints = bigEndian(body, 4);
      std::uint64_t need = 40 + 12 * npoints;
      for (int field : {8, 16, 24, 32}) need += bigEndian(body + field, 4);
      if (bigEndian(body + 36, 4) != 0) return reject("POLYDATA attributes are not decoded");
      if (need != body_bytes) return reject("polydata sections do not add up to the body");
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
          if (at + 4 > bytes) return reject("a polydata cell list is shorter than its count");
          const std::uint64_t k = bigEndian(body + offset + at, 4);
          if (at + 4 + 4 * k > bytes) return reject("a polydata cell runs past its section");
          if (field == 20) {  // polygons, fanned into triangles
            std::vector<std::uint64_t> v(static_cast<std::size_t>(k));
            for (std::uint64_t j = 0; j < k; ++j) {
              v[j] = bigEndian(body + offset + at + 4 + 4 * j, 4);
              if (v[j] >= npoints) return reject("a polygon indexes a point that does not exist");
            }
            for (std::size_t j = 2; j < v.size(); ++j)
              mesh.triangles.emplace_back(static_cast<int>(v[0]), static_cast<int>(v[j - 1]), static_cast<int>(v[j]));
          }
          at += 4 + 4 * k;
        }
        if (at != bytes) return reject("a polydata cell section has bytes beyond its cells");
        offset += bytes;
      }
      result.message.mesh = std::move(mesh);
    }
    result.message.decoded = true;
  }
  consume();
  result.status = ReadStatus::message;
  return result;
}

}  // namespace hipnav::streaming
