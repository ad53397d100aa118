// RecordingWriter: appends collect in an open chunk; a background thread seals, compresses and writes chunks.
#include <fcntl.h>
#include <unistd.h>
#include <zstd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <nlohmann/json.hpp>

#include "base/error.h"
#include "base/log.h"
#include "session/frame_codec.h"
#include "session/recording.h"
#include "session/recording_format.h"

namespace hipnav::session {

using detail::ByteWriter;
using detail::ChunkHeader;
using detail::ChunkType;
using detail::Compression;

struct RecordingWriter::PendingChunk {
  struct StreamCount {
    std::uint32_t count = 0;
    std::int64_t first = 0, last = 0;
  };
  std::string raw;
  std::uint32_t records = 0;
  std::int64_t first_time = 0, last_time = 0;
  std::chrono::steady_clock::time_point opened = std::chrono::steady_clock::now();
  nlohmann::json declarations = nlohmann::json::array();  // streams first seen in this chunk
  std::map<std::uint16_t, StreamCount> per_stream;
};

struct RecordingWriter::IndexEntry {
  std::uint64_t offset = 0;
  ChunkType type = ChunkType::records;
  std::uint32_t records = 0;
  std::int64_t first = 0, last = 0;
  std::map<std::uint16_t, PendingChunk::StreamCount> per_stream;
};

namespace {

void writeAll(int fd, const std::string& bytes, const std::filesystem::path& file) {
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw FileError(file.string(), std::string("write failed: ") + std::strerror(errno));
    done += static_cast<size_t>(n);
  }
}

// A stream's declaration (docs/recording-format.md): its id, name, kind, rate and, for images not stored raw, how.
nlohmann::json declarationJson(std::uint16_t id, const sensors::StreamInfo& info, const StreamCoding& coding) {
  nlohmann::json j = {{"id", id}, {"name", info.name}, {"kind", sensors::streamKindName(info.kind)}, {"rate_hz", info.nominal_rate_hz}};
  if (coding.image != ImageCoding::raw) j["coding"] = imageCodingName(coding.image);
  if (coding.image == ImageCoding::jpeg) j["jpeg_quality"] = coding.jpeg_quality;
  return j;
}

}  // namespace

void RecordingOptions::validate() const {
  if (!(chunk_duration_s > 0) || chunk_duration_s > 10)
    throw InvalidInput("recording: chunk_duration_s must be in (0, 10]");
  if (chunk_max_bytes < 1024 || chunk_max_bytes > detail::kMaxChunkBytes / 2)
    throw InvalidInput("recording: chunk_max_bytes must be in [1 KiB, 128 MiB]");
  if (zstd_level < 1 || zstd_level > 19) throw InvalidInput("recording: zstd_level must be in [1, 19]");
  if (max_pending_chunks == 0) throw InvalidInput("recording: max_pending_chunks must be >= 1");
  if (!nlohmann::json::accept(metadata_json)) throw InvalidInput("recording: metadata_json is not valid JSON");
  if (color_jpeg_quality < 0 || color_jpeg_quality > 100) throw InvalidInput("recording: color_jpeg_quality must be in [1, 100] (0: raw)");
  if (metadata_json.size() > detail::kMaxHeaderJson) throw InvalidInput("recording: metadata_json is over 1 MiB");
}

StreamCoding RecordingOptions::codingFor(sensors::StreamKind kind) const {
  using K = sensors::StreamKind;
  if ((kind == K::depth || kind == K::tof) && depth_delta) return {ImageCoding::delta16, 0};
  if (kind == K::color && color_jpeg_quality > 0) return {ImageCoding::jpeg, color_jpeg_quality};
  return {};
}

RecordingWriter::RecordingWriter(const std::filesystem::path& dir, RecordingOptions options)
    : options_(std::move(options)) {
  options_.validate();
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw FileError(dir.string(), "cannot create the recording folder: " + ec.message());
  file_ = dir / kRecordingFileName;
  fd_ = ::open(file_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd_ < 0)
    throw FileError(file_.string(), errno == EEXIST ? "a recording already exists here (never overwritten)"
                                                    : std::string("cannot create: ") + std::strerror(errno));
  std::string header;
  ByteWriter w(header);
  w.bytes(detail::kFileMagic, sizeof(detail::kFileMagic));
  w.put<std::uint32_t>(kRecordingFormatVersion);
  w.put<std::uint32_t>(static_cast<std::uint32_t>(options_.metadata_json.size()));
  w.bytes(options_.metadata_json.data(), options_.metadata_json.size());
  w.put(detail::crc32(std::string_view(header).substr(sizeof(detail::kFileMagic))));
  writeAll(fd_, header, file_);
  offset_ = header.size();
  thread_ = std::thread([this] { writerLoop(); });
}

RecordingWriter::~RecordingWriter() {
  try {
    close();
  } catch (const std::exception& e) {
    log::error(std::string("recording: ") + e.what());
  }
}

RecordingWriter::StreamState& RecordingWriter::streamLocked(const std::string& name, sensors::StreamKind kind,
                                                             double rate_hz) {
  auto it = streams_.find(name);
  if (it != streams_.end()) {
    if (it->second.info.kind != kind)
      throw InvalidInput("recording: stream '" + name + "' is " + sensors::streamKindName(it->second.info.kind) +
                         ", not " + sensors::streamKindName(kind));
    return it->second;
  }
  if (streams_.size() >= 65535) throw InvalidInput("recording: too many streams");
  StreamState state;
  state.id = static_cast<std::uint16_t>(streams_.size());
  state.info = {name, kind, rate_hz};
  state.coding = options_.codingFor(kind);
  undeclared_.push_back(name);
  return streams_.emplace(name, state).first->second;
}

void RecordingWriter::addStream(const sensors::StreamInfo& stream) {
  std::lock_guard lock(mutex_);
  streamLocked(stream.name, stream.kind, stream.nominal_rate_hz);
}

bool RecordingWriter::append(const std::string& stream, const sensors::Frame& frame) {
  std::unique_lock lock(mutex_);
  if (pending_.size() >= options_.max_pending_chunks) {
    ++stats_.waits;
    written_.wait(lock, [&] { return closing_ || closed_ || pending_.size() < options_.max_pending_chunks; });
  }
  if (closing_ || closed_) return false;
  detail::checkEncodable(frame);  // the reader's limits, enforced before anything is written
  StreamState& state = streamLocked(stream, sensors::streamKindOf(frame), 0);
  if (!open_chunk_) open_chunk_ = std::make_unique<PendingChunk>();
  PendingChunk& chunk = *open_chunk_;

  bool include_map = false;
  const auto* tof = std::get_if<sensors::TofFrame>(&frame);
  if (tof) include_map = tof->unprojection != state.map_in_chunk;
  const size_t record_start = chunk.raw.size();
  try {
    ByteWriter w(chunk.raw);
    w.put(state.id);
    w.put(static_cast<std::uint8_t>(frame.index()));
    w.put<std::uint32_t>(0);
    detail::encodeFrame(frame, include_map, state.coding, w);
  } catch (...) {
    chunk.raw.resize(record_start);  // a failed append leaves the chunk as it was
    throw;
  }
  if (tof) state.map_in_chunk = tof->unprojection;
  const size_t length_at = record_start + 3;
  const auto length = static_cast<std::uint32_t>(chunk.raw.size() - length_at - 4);
  std::memcpy(chunk.raw.data() + length_at, &length, 4);

  const std::int64_t t = sensors::headerOf(frame).host_time_ns;
  chunk.first_time = chunk.records == 0 ? t : std::min(chunk.first_time, t);
  chunk.last_time = chunk.records == 0 ? t : std::max(chunk.last_time, t);
  ++chunk.records;
  auto& count = chunk.per_stream[state.id];
  count.first = count.count == 0 ? t : std::min(count.first, t);
  count.last = count.count == 0 ? t : std::max(count.last, t);
  ++count.count;
  ++stats_.frames;
  stats_.raw_bytes += length + 7;
  if (chunk.raw.size() >= options_.chunk_max_bytes ||
      static_cast<double>(chunk.last_time - chunk.first_time) >= options_.chunk_duration_s * 1e9)
    sealLocked();
  return true;
}

void RecordingWriter::sealLocked() {
  if (!open_chunk_ && undeclared_.empty()) return;
  if (!open_chunk_) open_chunk_ = std::make_unique<PendingChunk>();
  for (const auto& name : undeclared_) {
    const StreamState& state = streams_.at(name);
    open_chunk_->declarations.push_back(declarationJson(state.id, state.info, state.coding));
  }
  undeclared_.clear();
  for (auto& [_, state] : streams_) state.map_in_chunk.reset();  // the next chunk must carry its own maps
  pending_.push_back(std::move(open_chunk_));
  ++sealed_;
  wake_.notify_one();
}

void RecordingWriter::writerLoop() {
  const auto tick = std::chrono::duration<double>(options_.chunk_duration_s / 4);
  const auto max_age = std::chrono::duration<double>(options_.chunk_duration_s);
  std::unique_lock lock(mutex_);
  while (true) {
    wake_.wait_for(lock, tick, [&] { return closing_ || !pending_.empty(); });
    if (open_chunk_ && (closing_ || std::chrono::steady_clock::now() - open_chunk_->opened >= max_age)) sealLocked();
    if (pending_.empty()) {
      if (closing_) return;
      continue;
    }
    std::unique_ptr<PendingChunk> chunk = std::move(pending_.front());
    pending_.pop_front();
    lock.unlock();
    try {
      writeChunk(*chunk);
    } catch (const std::exception& e) {
      lock.lock();
      write_error_ = e.what();
      ++written_count_;
      written_.notify_all();
      continue;
    }
    lock.lock();
    ++written_count_;
    written_.notify_all();
  }
}

void RecordingWriter::writeChunk(PendingChunk& chunk) {
  std::string bytes;
  std::vector<IndexEntry> entries;
  auto addChunk = [&](ChunkType type, Compression compression, const std::string& payload, std::uint32_t raw_size,
                      IndexEntry entry) {
    ChunkHeader h;
    h.type = type;
    h.compression = compression;
    h.chunk_index = index_.size() + entries.size();
    h.stored_size = static_cast<std::uint32_t>(payload.size());
    h.raw_size = raw_size;
    h.record_count = entry.records;
    h.first_host_time_ns = entry.first;
    h.last_host_time_ns = entry.last;
    h.payload_crc = detail::crc32(payload);
    entry.offset = offset_ + bytes.size();
    entry.type = type;
    bytes += h.encode();
    bytes += payload;
    entries.push_back(std::move(entry));
  };

  if (!chunk.declarations.empty()) {
    const std::string json = nlohmann::json{{"streams", chunk.declarations}}.dump();
    addChunk(ChunkType::streams, Compression::none, json, static_cast<std::uint32_t>(json.size()), {});
  }
  if (chunk.records > 0) {
    std::string compressed(ZSTD_compressBound(chunk.raw.size()), '\0');
    const size_t size = ZSTD_compress(compressed.data(), compressed.size(), chunk.raw.data(), chunk.raw.size(),
                                      options_.zstd_level);
    if (ZSTD_isError(size)) throw FileError(file_.string(), std::string("zstd: ") + ZSTD_getErrorName(size));
    compressed.resize(size);
    IndexEntry entry;
    entry.records = chunk.records;
    entry.first = chunk.first_time;
    entry.last = chunk.last_time;
    entry.per_stream = chunk.per_stream;
    addChunk(ChunkType::records, Compression::zstd, compressed, static_cast<std::uint32_t>(chunk.raw.size()), entry);
  }
  // One write per sealed chunk: a crash leaves at most this chunk incomplete. After a failed write nothing more is
  // written (offsets would no longer match), and the index lists only what reached the file.
  {
    std::lock_guard lock(mutex_);
    if (!write_error_.empty()) return;
  }
  writeAll(fd_, bytes, file_);
  offset_ += bytes.size();
  std::lock_guard lock(mutex_);
  for (auto& e : entries) {
    if (e.type == ChunkType::records) {
      ++stats_.chunks;
      stats_.frames_written += e.records;
    }
    index_.push_back(std::move(e));
  }
  stats_.stored_bytes = offset_;
}

void RecordingWriter::flush() {
  std::unique_lock lock(mutex_);
  if (closed_) return;
  sealLocked();
  const std::uint64_t target = sealed_;
  written_.wait(lock, [&] { return written_count_ >= target; });
  if (!write_error_.empty()) throw FileError(file_.string(), write_error_);
}

void RecordingWriter::close() {
  {
    std::lock_guard lock(mutex_);
    if (closed_) return;
    sealLocked();
    closing_ = true;  // the writer thread writes what is pending, then ends
    wake_.notify_all();
    written_.notify_all();
  }
  thread_.join();
  std::lock_guard lock(mutex_);
  closed_ = true;
  std::string error = write_error_;
  if (error.empty()) {
    try {
      writeIndexAndFooterLocked();
    } catch (const std::exception& e) {
      error = e.what();
    }
  }
  ::close(fd_);
  fd_ = -1;
  if (!error.empty()) throw FileError(file_.string(), error);
}

void RecordingWriter::writeIndexAndFooterLocked() {
  // Index: one entry per chunk, with per-stream counts, so readers need not decompress anything to summarise.
  std::string payload;
  ByteWriter w(payload);
  w.put<std::uint32_t>(static_cast<std::uint32_t>(index_.size()));
  for (const auto& e : index_) {
    w.put(e.offset);
    w.put(static_cast<std::uint8_t>(e.type));
    w.put(e.records);
    w.put(e.first);
    w.put(e.last);
    w.put<std::uint16_t>(static_cast<std::uint16_t>(e.per_stream.size()));
    for (const auto& [id, c] : e.per_stream) {
      w.put(id);
      w.put(c.count);
      w.put(c.first);
      w.put(c.last);
    }
  }
  ChunkHeader h;
  h.type = ChunkType::index;
  h.chunk_index = index_.size();
  h.stored_size = h.raw_size = static_cast<std::uint32_t>(payload.size());
  h.payload_crc = detail::crc32(payload);
  std::string tail = h.encode() + payload;
  std::string footer;
  ByteWriter f(footer);
  f.bytes(detail::kFooterMagic, sizeof(detail::kFooterMagic));
  f.put<std::uint64_t>(offset_);
  f.put(detail::crc32(footer));
  f.put<std::uint32_t>(0);
  tail += footer;
  writeAll(fd_, tail, file_);
  if (::fsync(fd_) != 0) throw FileError(file_.string(), std::string("fsync failed: ") + std::strerror(errno));
}

RecordingStatistics RecordingWriter::statistics() const {
  std::lock_guard lock(mutex_);
  RecordingStatistics s = stats_;
  s.chunks_pending = sealed_ - written_count_;
  return s;
}

}  // namespace hipnav::session
