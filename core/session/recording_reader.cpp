// RecordingReader: the index when the file was closed cleanly, otherwise a scan that stops at the first damage.
#include <zstd.h>

#include <algorithm>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "base/error.h"
#include "session/frame_codec.h"
#include "session/recording.h"
#include "session/recording_format.h"

namespace hipnav::session {

using detail::ByteReader;
using detail::ChunkHeader;
using detail::ChunkType;
using detail::DecodeError;

double StreamSummary::measuredRateHz() const {
  if (frames < 2 || last_host_time_ns <= first_host_time_ns) return 0;
  return static_cast<double>(frames - 1) / (static_cast<double>(last_host_time_ns - first_host_time_ns) * 1e-9);
}

struct RecordingReader::State {
  std::string name;
  std::string bytes;  // memory mode
  std::unique_ptr<std::ifstream> file;
  std::uint64_t size = 0;

  int version = 0;
  std::string metadata;
  std::uint64_t data_start = 0;
  std::map<std::uint16_t, StreamSummary> streams;
  std::vector<StreamSummary> stream_list;
  struct ChunkRef {
    std::uint64_t offset;
    ChunkHeader header;
  };
  std::vector<ChunkRef> chunks;  // record chunks in file order
  RecordingHealth health;
  std::uint64_t stored_bytes = 0, raw_bytes = 0;

  // Cursor.
  size_t next_chunk = 0;
  std::vector<Record> decoded;
  size_t next_record = 0;
  bool stopped_at_damage = false;

  std::string readAt(std::uint64_t offset, std::uint64_t length) {
    if (offset > size || length > size - offset) throw DecodeError("read past the end of the file");
    if (!file) return bytes.substr(offset, length);
    std::string out(length, '\0');
    file->clear();
    file->seekg(static_cast<std::streamoff>(offset));
    file->read(out.data(), static_cast<std::streamsize>(length));
    if (static_cast<std::uint64_t>(file->gcount()) != length) throw DecodeError("short read");
    return out;
  }

  [[noreturn]] void formatError(const std::string& reason) const { throw FormatError(name, "", reason); }

  void readFileHeader() {
    if (size < 20) formatError("not a hipnav recording (too short for the file header)");
    const std::string head = readAt(0, 16);
    if (head.compare(0, 8, std::string(detail::kFileMagic, 8)) != 0) formatError("not a hipnav recording (bad magic)");
    ByteReader r(std::string_view(head).substr(8));
    version = static_cast<int>(r.get<std::uint32_t>());
    if (version < 1 || version > kRecordingFormatVersion)
      formatError("recording format version " + std::to_string(version) + " is not supported (this hipnav reads 1 to " +
                  std::to_string(kRecordingFormatVersion) + ")");
    const auto json_length = r.get<std::uint32_t>();
    if (json_length > detail::kMaxHeaderJson || 16 + json_length + 4 > size) formatError("file header is corrupt");
    metadata = readAt(16, json_length);
    const std::string stored_crc = readAt(16 + json_length, 4);
    std::uint32_t crc = 0;
    std::memcpy(&crc, stored_crc.data(), 4);
    if (crc != detail::crc32(readAt(8, 8 + json_length))) formatError("file header checksum mismatch");
    data_start = 16 + json_length + 4;
  }

  // A declaration's image coding (version 2; version 1 stored every image raw), checked against the stream's kind.
  StreamCoding codingOf(const nlohmann::json& s, const sensors::StreamInfo& info) const {
    StreamCoding coding;
    if (!s.contains("coding")) return coding;
    if (version < 2) throw DecodeError("stream '" + info.name + "' declares a coding, which format version 1 has not");
    const auto image = s["coding"].is_string() ? imageCodingNamed(s["coding"].get<std::string>()) : std::nullopt;
    if (!image) throw DecodeError("stream '" + info.name + "' has an unknown coding " + s["coding"].dump());
    using K = sensors::StreamKind;
    const bool fits = *image == ImageCoding::raw || (*image == ImageCoding::delta16 && (info.kind == K::depth || info.kind == K::tof)) ||
                      (*image == ImageCoding::jpeg && info.kind == K::color);
    if (!fits) throw DecodeError("stream '" + info.name + "' (" + sensors::streamKindName(info.kind) + ") cannot be coded " + imageCodingName(*image));
    coding.image = *image;
    if (*image == ImageCoding::jpeg) {
      const auto quality = s.value("jpeg_quality", nlohmann::json());
      if (!quality.is_number_integer() || quality.get<int>() < 1 || quality.get<int>() > 100)
        throw DecodeError("stream '" + info.name + "' is JPEG without a jpeg_quality in 1..100");
      coding.jpeg_quality = quality.get<int>();
    }
    return coding;
  }

  void declareStreams(const std::string& json_text, std::uint64_t offset) {
    const auto j = nlohmann::json::parse(json_text, nullptr, false);
    if (j.is_discarded() || !j.contains("streams") || !j["streams"].is_array())
      throw DecodeError("stream declarations at offset " + std::to_string(offset) + " are not valid");
    for (const auto& s : j["streams"]) {
      if (!s.is_object() || !s.value("id", nlohmann::json()).is_number_unsigned() || !s.value("name", nlohmann::json()).is_string() ||
          !s.value("kind", nlohmann::json()).is_string())
        throw DecodeError("a stream declaration lacks id, name or kind");
      StreamSummary summary;
      const auto id = s["id"].get<std::uint64_t>();
      if (id > 65535) throw DecodeError("stream id out of range");
      summary.id = static_cast<std::uint16_t>(id);
      summary.info.name = s["name"].get<std::string>();
      const std::string kind = s["kind"].get<std::string>();
      bool known = false;
      for (int k = 0; k < sensors::kStreamKindCount; ++k)
        if (kind == sensors::streamKindName(static_cast<sensors::StreamKind>(k))) {
          summary.info.kind = static_cast<sensors::StreamKind>(k);
          known = true;
        }
      if (!known) throw DecodeError("unknown stream kind '" + kind + "'");
      if (s.contains("rate_hz") && s["rate_hz"].is_number()) summary.info.nominal_rate_hz = s["rate_hz"].get<double>();
      summary.coding = codingOf(s, summary.info);
      streams.emplace(summary.id, summary);
    }
  }

  std::string payloadOf(const ChunkRef& chunk) {
    const std::string stored = readAt(chunk.offset + detail::kChunkHeaderSize, chunk.header.stored_size);
    if (detail::crc32(stored) != chunk.header.payload_crc) throw DecodeError("payload checksum mismatch");
    if (chunk.header.compression == detail::Compression::none) return stored;
    // The zstd frame declares its size: check it before allocating what the chunk header claims.
    const unsigned long long declared = ZSTD_getFrameContentSize(stored.data(), stored.size());
    if (declared != chunk.header.raw_size) throw DecodeError("compressed size does not match the chunk header");
    std::string raw(chunk.header.raw_size, '\0');
    const size_t n = ZSTD_decompress(raw.data(), raw.size(), stored.data(), stored.size());
    if (ZSTD_isError(n)) throw DecodeError(std::string("zstd: ") + ZSTD_getErrorName(n));
    if (n != raw.size()) throw DecodeError("decompressed size differs from the chunk header");
    return raw;
  }

  std::vector<Record> decodeRecords(const ChunkRef& chunk) {
    const std::string raw = payloadOf(chunk);
    ByteReader r(raw);
    std::vector<Record> records;
    std::map<std::uint16_t, std::shared_ptr<const sensors::UnprojectionMap>> maps;  // per chunk: chunks stand alone
    while (r.remaining() > 0) {
      const auto id = r.get<std::uint16_t>();
      const auto kind = r.get<std::uint8_t>();
      const auto length = r.get<std::uint32_t>();
      const auto it = streams.find(id);
      if (it == streams.end()) throw DecodeError("record of undeclared stream " + std::to_string(id));
      if (kind != static_cast<std::uint8_t>(it->second.info.kind))
        throw DecodeError("record kind differs from stream '" + it->second.info.name + "'");
      if (length > r.remaining()) throw DecodeError("record is truncated");
      const size_t start = r.position();
      ByteReader body(raw.data() + start, length);
      auto frame = std::make_shared<sensors::Frame>(detail::decodeFrame(it->second.info.kind, it->second.coding, body, maps[id]));
      if (body.remaining() != 0) throw DecodeError("record has " + std::to_string(body.remaining()) + " extra bytes");
      r.skip(length);
      records.push_back({it->second.info.name, std::move(frame)});
    }
    if (records.size() != chunk.header.record_count) throw DecodeError("record count differs from the chunk header");
    return records;
  }

  void addToSummary(std::uint16_t id, std::uint64_t count, std::int64_t first, std::int64_t last) {
    auto it = streams.find(id);
    if (it == streams.end()) throw DecodeError("index names undeclared stream " + std::to_string(id));
    StreamSummary& s = it->second;
    s.first_host_time_ns = s.frames == 0 ? first : std::min(s.first_host_time_ns, first);
    s.last_host_time_ns = s.frames == 0 ? last : std::max(s.last_host_time_ns, last);
    s.frames += count;
  }

  // Fills chunks and streams from the index; on any failure leaves both empty so the scan starts clean.
  bool readIndex() {
    const bool ok = readIndexUnchecked();
    if (!ok) {
      chunks.clear();
      streams.clear();
    }
    return ok;
  }

  bool readIndexUnchecked() {
    if (size < data_start + detail::kFooterSize) return false;
    const std::string footer = readAt(size - detail::kFooterSize, detail::kFooterSize);
    if (footer.compare(0, 8, std::string(detail::kFooterMagic, 8)) != 0) return false;
    ByteReader f(footer);
    f.skip(8);
    const auto index_offset = f.get<std::uint64_t>();
    const auto crc = f.get<std::uint32_t>();
    if (crc != detail::crc32(std::string_view(footer).substr(0, 16))) return false;
    try {
      ChunkRef index_ref{index_offset, ChunkHeader::decode(readAt(index_offset, detail::kChunkHeaderSize))};
      if (index_ref.header.type != ChunkType::index) return false;
      const std::string payload = payloadOf(index_ref);
      ByteReader r(payload);
      const auto entries = r.get<std::uint32_t>();
      std::vector<std::pair<std::uint64_t, ChunkType>> refs;
      struct Count { std::uint16_t id; std::uint32_t count; std::int64_t first, last; };
      std::vector<Count> counts;
      for (std::uint32_t i = 0; i < entries; ++i) {
        const auto offset = r.get<std::uint64_t>();
        const auto type = static_cast<ChunkType>(r.get<std::uint8_t>());
        r.get<std::uint32_t>();
        r.get<std::int64_t>();
        r.get<std::int64_t>();
        const auto n = r.get<std::uint16_t>();
        for (std::uint16_t k = 0; k < n; ++k) {
          Count c{r.get<std::uint16_t>(), r.get<std::uint32_t>(), r.get<std::int64_t>(), r.get<std::int64_t>()};
          counts.push_back(c);
        }
        refs.emplace_back(offset, type);
      }
      for (const auto& [offset, type] : refs) {
        ChunkRef ref{offset, ChunkHeader::decode(readAt(offset, detail::kChunkHeaderSize))};
        if (ref.header.type != type) return false;
        if (type == ChunkType::streams) declareStreams(payloadOf(ref), offset);
        else if (type == ChunkType::records) chunks.push_back(ref);
      }
      for (const auto& c : counts) addToSummary(c.id, c.count, c.first, c.last);
    } catch (const DecodeError&) {
      return false;
    }
    return true;
  }

  void scan() {
    std::uint64_t offset = data_start;
    auto damage = [&](const std::string& what) {
      health.bytes_ignored = size - offset;
      health.warnings.push_back("offset " + std::to_string(offset) + ": " + what + "; the last " +
                                std::to_string(health.bytes_ignored) +
                                " bytes are ignored (the recording was not closed cleanly)");
    };
    while (offset < size) {
      if (size - offset < detail::kChunkHeaderSize) {
        damage("incomplete chunk header");
        return;
      }
      ChunkRef ref{offset, {}};
      try {
        ref.header = ChunkHeader::decode(readAt(offset, detail::kChunkHeaderSize));
        if (ref.header.stored_size > size - offset - detail::kChunkHeaderSize) {
          damage("chunk " + std::to_string(ref.header.chunk_index) + " is truncated");
          return;
        }
        if (ref.header.type == ChunkType::streams) {
          declareStreams(payloadOf(ref), offset);
        } else if (ref.header.type == ChunkType::records) {
          // Decoding proves the chunk usable and gives the per-stream counts the missing index would have held.
          const auto records = decodeRecords(ref);
          for (const auto& rec : records) {
            const std::int64_t t = sensors::headerOf(*rec.frame).host_time_ns;
            for (auto& [id, s] : streams)
              if (s.info.name == rec.stream) addToSummary(id, 1, t, t);
          }
          chunks.push_back(ref);
        }
      } catch (const DecodeError& e) {
        damage(std::string("damaged chunk: ") + e.what());
        return;
      }
      offset += detail::kChunkHeaderSize + ref.header.stored_size;
    }
    health.warnings.push_back("the recording has no index (it was not closed cleanly); all " +
                              std::to_string(chunks.size()) + " complete chunks were recovered");
  }

  void finishOpen() {
    readFileHeader();
    health.closed_cleanly = readIndex();
    if (!health.closed_cleanly) scan();
    for (const auto& c : chunks) {
      stored_bytes += c.header.stored_size;
      raw_bytes += c.header.raw_size;
    }
    for (const auto& [_, s] : streams) stream_list.push_back(s);
  }
};

RecordingReader::RecordingReader(std::unique_ptr<State> state) : state_(std::move(state)) {}
RecordingReader::RecordingReader(RecordingReader&&) noexcept = default;
RecordingReader& RecordingReader::operator=(RecordingReader&&) noexcept = default;
RecordingReader::~RecordingReader() = default;

RecordingReader RecordingReader::open(const std::filesystem::path& path) {
  std::error_code ec;
  const std::filesystem::path file = std::filesystem::is_directory(path, ec) ? path / kRecordingFileName : path;
  auto state = std::make_unique<State>();
  state->name = file.string();
  state->file = std::make_unique<std::ifstream>(file, std::ios::binary);
  if (!*state->file) throw FileError(file.string(), "cannot open the recording");
  state->size = std::filesystem::file_size(file, ec);
  if (ec) throw FileError(file.string(), "cannot read the file size: " + ec.message());
  try {
    state->finishOpen();
  } catch (const DecodeError& e) {
    throw FormatError(file.string(), "", e.what());
  }
  return RecordingReader(std::move(state));
}

RecordingReader RecordingReader::openBytes(std::string bytes, const std::string& name) {
  auto state = std::make_unique<State>();
  state->name = name;
  state->bytes = std::move(bytes);
  state->size = state->bytes.size();
  try {
    state->finishOpen();
  } catch (const DecodeError& e) {
    throw FormatError(name, "", e.what());
  }
  return RecordingReader(std::move(state));
}

int RecordingReader::formatVersion() const { return state_->version; }
const std::string& RecordingReader::metadataJson() const { return state_->metadata; }
const std::vector<StreamSummary>& RecordingReader::streams() const { return state_->stream_list; }
const RecordingHealth& RecordingReader::health() const { return state_->health; }
std::uint64_t RecordingReader::chunkCount() const { return state_->chunks.size(); }
std::uint64_t RecordingReader::storedBytes() const { return state_->stored_bytes; }
std::uint64_t RecordingReader::rawBytes() const { return state_->raw_bytes; }

std::int64_t RecordingReader::startTimeNs() const {
  std::int64_t t = 0;
  bool any = false;
  for (const auto& c : state_->chunks) {
    t = any ? std::min(t, c.header.first_host_time_ns) : c.header.first_host_time_ns;
    any = true;
  }
  return t;
}

std::int64_t RecordingReader::endTimeNs() const {
  std::int64_t t = 0;
  for (const auto& c : state_->chunks) t = std::max(t, c.header.last_host_time_ns);
  return t;
}

std::optional<RecordingReader::Record> RecordingReader::next() {
  State& s = *state_;
  while (s.next_record >= s.decoded.size()) {
    if (s.stopped_at_damage || s.next_chunk >= s.chunks.size()) return std::nullopt;
    const auto& chunk = s.chunks[s.next_chunk++];
    try {
      s.decoded = s.decodeRecords(chunk);
    } catch (const DecodeError& e) {
      s.health.warnings.push_back("offset " + std::to_string(chunk.offset) + ": chunk " +
                                  std::to_string(chunk.header.chunk_index) + " cannot be decoded (" + e.what() +
                                  "); reading stops here");
      s.decoded.clear();
      s.stopped_at_damage = true;
      return std::nullopt;
    }
    s.next_record = 0;
  }
  return s.decoded[s.next_record++];
}

void RecordingReader::seek(std::int64_t host_time_ns) {
  State& s = *state_;
  s.decoded.clear();
  s.next_record = 0;
  s.stopped_at_damage = false;
  s.next_chunk = 0;
  while (s.next_chunk < s.chunks.size() && s.chunks[s.next_chunk].header.last_host_time_ns < host_time_ns)
    ++s.next_chunk;
  if (host_time_ns == INT64_MIN) return;
  // Step over the earlier records of the first chunk that reaches the target, then unread the first later one.
  while (auto record = next()) {
    if (sensors::headerOf(*record->frame).host_time_ns >= host_time_ns) {
      --s.next_record;
      return;
    }
  }
}

}  // namespace hipnav::session
