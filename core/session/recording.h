// Session recordings: every stream of a session in one crash-safe, compressed, indexed file (format version 1,
// docs/recording-format.md). A recording is a folder holding session.hnrec (and, from the simulator, truth.jsonl).
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "sensors/frames.h"
#include "sensors/source.h"

namespace hipnav::session {

constexpr int kRecordingFormatVersion = 2;  // written; versions 1 and 2 are read
constexpr const char* kRecordingFileName = "session.hnrec";

// How a stream's images are stored (its declaration says; docs/recording-format.md): raw rows; uint16 images
// (depth, ToF) as row deltas in byte planes, lossless and tighter under zstd; colour images as JPEG (lossy).
enum class ImageCoding : std::uint8_t { raw = 0, delta16 = 1, jpeg = 2 };
const char* imageCodingName(ImageCoding coding);
std::optional<ImageCoding> imageCodingNamed(const std::string& name);
struct StreamCoding {
  ImageCoding image = ImageCoding::raw;
  int jpeg_quality = 0;  // 1..100 with jpeg
  bool operator==(const StreamCoding&) const = default;
};

struct RecordingOptions {
  double chunk_duration_s = 0.25;             // a chunk spans at most this much of its records' host time and is
                                              // sealed at least this often: with the writer caught up, the most a
                                              // crash loses
  size_t chunk_max_bytes = 16u << 20;         // or when its raw records reach this size
  int zstd_level = 1;                         // 1 keeps up with all sensors on 2 cores (see the benchmark)
  size_t max_pending_chunks = 8;              // chunks waiting for compression before append() waits
  std::string metadata_json = "{}";           // stored in the file header (scenario, plan, operator, ...)
  // Images: depth and ToF streams as row deltas (lossless; false: raw rows, as format version 1 stored them), colour
  // streams raw or, with color_jpeg_quality in 1..100, as JPEG of that quality (lossy; IR and depth never are).
  bool depth_delta = true;
  int color_jpeg_quality = 0;
  StreamCoding codingFor(sensors::StreamKind kind) const;
  void validate() const;                      // throws InvalidInput
};

struct RecordingStatistics {
  std::uint64_t frames = 0;
  std::uint64_t waits = 0;  // appends that waited for compression to catch up
  std::uint64_t chunks = 0;
  std::uint64_t frames_written = 0;  // in chunks that have reached the file (a crash keeps them)
  std::uint64_t chunks_pending = 0;  // sealed, not yet written
  std::uint64_t raw_bytes = 0;
  std::uint64_t stored_bytes = 0;
};

// Writes a recording. append() is thread-safe and does not touch the disk: records collect in a chunk that a
// background thread compresses and writes at least every chunk_duration_s. When compression falls behind by
// max_pending_chunks, append() waits, so nothing is lost; live sources feed the writer through their own
// latest-wins queue, so a sensor never waits for it.
class RecordingWriter {
 public:
  // Creates `dir` if needed and dir/session.hnrec. Throws FileError if the recording exists or cannot be created.
  explicit RecordingWriter(const std::filesystem::path& dir, RecordingOptions options = {});
  ~RecordingWriter();  // close()
  RecordingWriter(const RecordingWriter&) = delete;
  RecordingWriter& operator=(const RecordingWriter&) = delete;

  // Declares a stream (optional: append() declares unknown streams with the frame's kind).
  void addStream(const sensors::StreamInfo& stream);
  // Returns false (and writes nothing) once the writer is closed. Throws InvalidInput for a frame the format
  // cannot hold (a ToF frame without its unprojection map, a string, image or joint count over the format's
  // limits, or a stream whose kind changed): nothing of it is written.
  bool append(const std::string& stream, const sensors::Frame& frame);
  // Writes everything appended so far and waits for it to reach the file.
  void flush();
  // Flushes, writes the index and the footer. Further appends are refused. Throws FileError on a write error.
  void close();

  RecordingStatistics statistics() const;
  const std::filesystem::path& file() const { return file_; }

 private:
  struct PendingChunk;
  struct StreamState {
    std::uint16_t id = 0;
    sensors::StreamInfo info;
    StreamCoding coding;
    std::shared_ptr<const sensors::UnprojectionMap> map_in_chunk;  // written in the open chunk (kept alive, so a
                                                                   // new map never shares a freed one's address)
  };
  StreamState& streamLocked(const std::string& name, sensors::StreamKind kind, double rate_hz);
  void sealLocked();
  void writerLoop();
  void writeChunk(PendingChunk& chunk);
  void writeIndexAndFooterLocked();

  std::filesystem::path file_;
  RecordingOptions options_;
  int fd_ = -1;
  std::uint64_t offset_ = 0;

  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable written_;
  std::map<std::string, StreamState> streams_;
  std::vector<std::string> undeclared_;  // streams declared since the last chunk was sealed
  std::unique_ptr<PendingChunk> open_chunk_;
  std::deque<std::unique_ptr<PendingChunk>> pending_;
  std::uint64_t sealed_ = 0, written_count_ = 0;
  bool closing_ = false, closed_ = false;
  std::string write_error_;
  RecordingStatistics stats_;
  struct IndexEntry;
  std::vector<IndexEntry> index_;
  std::thread thread_;
};

struct StreamSummary {
  std::uint16_t id = 0;
  sensors::StreamInfo info;
  StreamCoding coding;
  std::uint64_t frames = 0;
  std::int64_t first_host_time_ns = 0;
  std::int64_t last_host_time_ns = 0;
  double measuredRateHz() const;
};

struct RecordingHealth {
  bool closed_cleanly = false;          // index and footer present
  std::vector<std::string> warnings;    // damage found, each with its byte offset
  std::uint64_t bytes_ignored = 0;      // after the last complete chunk
  bool damaged() const { return !warnings.empty(); }
};

// Reads a recording. A recording cut short by a crash opens with every chunk before the damage and a warning;
// a file that is not a recording at all throws.
class RecordingReader {
 public:
  struct Record {
    std::string stream;
    sensors::FramePtr frame;
  };

  // `path` is the recording folder or its session.hnrec. Throws FileError / FormatError.
  static RecordingReader open(const std::filesystem::path& path);
  // The same from bytes in memory (fuzzing, network); `name` labels messages.
  static RecordingReader openBytes(std::string bytes, const std::string& name);

  RecordingReader(RecordingReader&&) noexcept;
  RecordingReader& operator=(RecordingReader&&) noexcept;
  ~RecordingReader();

  int formatVersion() const;
  const std::string& metadataJson() const;
  const std::vector<StreamSummary>& streams() const;
  const RecordingHealth& health() const;
  std::int64_t startTimeNs() const;  // first record's host time (0 when empty)
  std::int64_t endTimeNs() const;
  std::uint64_t chunkCount() const;
  std::uint64_t storedBytes() const;
  std::uint64_t rawBytes() const;

  // Records in recorded order. Returns nullopt at the end. A chunk that fails to decode ends the reading there
  // and adds a warning to health().
  std::optional<Record> next();
  // Positions next() at the first record whose host time is >= host_time_ns.
  void seek(std::int64_t host_time_ns);
  void rewind() { seek(INT64_MIN); }

 private:
  struct State;
  explicit RecordingReader(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

}  // namespace hipnav::session
