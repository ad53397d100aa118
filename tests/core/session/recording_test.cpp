// Recordings: exact round trip of every frame type, seeking, damaged and foreign files.
#include "session/recording.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "base/error.h"
#include "support/frames.h"
#include "support/temp_dir.h"

namespace hipnav::session {
namespace {

using hipnav::testing::expectSameFrame;
using hipnav::testing::makeFrame;
using hipnav::testing::readFile;
using hipnav::testing::TempDir;
using hipnav::testing::writeFile;
using sensors::StreamKind;
using ::testing::HasSubstr;

constexpr std::int64_t kMs = 1'000'000;

struct Written {
  std::vector<std::pair<std::string, sensors::Frame>> frames;
};

// Records `per_stream` frames of every kind, interleaved, 10 ms apart, in chunks of ~50 ms.
Written writeMixed(const std::filesystem::path& dir, int per_stream, bool close = true) {
  std::mt19937_64 rng(99);
  Written written;
  RecordingOptions options;
  options.chunk_max_bytes = 64 * 1024;
  options.metadata_json = R"({"scenario":"unit test"})";
  RecordingWriter writer(dir, options);
  std::int64_t t = 1'000 * kMs;
  for (int i = 0; i < per_stream; ++i)
    for (int k = 0; k < sensors::kStreamKindCount; ++k) {
      const auto kind = static_cast<StreamKind>(k);
      const std::string stream = std::string(sensors::streamKindName(kind)) + (k == 0 ? "_hl1" : "");
      auto frame = makeFrame(kind, static_cast<std::uint64_t>(i), t, rng);
      EXPECT_TRUE(writer.append(stream, frame));
      written.frames.emplace_back(stream, std::move(frame));
      t += 10 * kMs / sensors::kStreamKindCount;
    }
  if (close) writer.close();
  else writer.flush();
  return written;
}

TEST(Recording, RoundTripsEveryFrameTypeBitForBit) {
  TempDir dir;
  const Written written = writeMixed(dir.path(), 40);
  RecordingReader reader = RecordingReader::open(dir.path());
  EXPECT_TRUE(reader.health().closed_cleanly);
  EXPECT_FALSE(reader.health().damaged());
  EXPECT_EQ(reader.formatVersion(), 2);
  EXPECT_EQ(reader.metadataJson(), R"({"scenario":"unit test"})");
  EXPECT_GT(reader.chunkCount(), 3u);
  ASSERT_EQ(reader.streams().size(), 8u);
  for (const auto& s : reader.streams()) EXPECT_EQ(s.frames, 40u) << s.info.name;

  size_t i = 0;
  while (auto record = reader.next()) {
    ASSERT_LT(i, written.frames.size());
    EXPECT_EQ(record->stream, written.frames[i].first);
    expectSameFrame(*record->frame, written.frames[i].second);
    ++i;
  }
  EXPECT_EQ(i, written.frames.size());
}

TEST(Recording, SummaryGivesCountsRatesAndDuration) {
  TempDir dir;
  writeMixed(dir.path(), 50);
  const RecordingReader reader = RecordingReader::open(dir.path() / kRecordingFileName);
  for (const auto& s : reader.streams()) {
    EXPECT_NEAR(s.measuredRateHz(), 100.0, 0.01) << s.info.name;  // 10 ms apart per stream
    EXPECT_EQ(s.info.kind, static_cast<StreamKind>(s.id));
  }
  EXPECT_EQ(reader.startTimeNs(), 1'000 * kMs);
  EXPECT_EQ(reader.endTimeNs() - reader.startTimeNs(), 399 * 1'250'000);  // 400 frames, 1.25 ms apart
}

// Both depth conventions (along the optical axis, has_map 1; along the ray, 2: the HoloLens 2 AHAT) come back.
class RecordingTofMap : public ::testing::TestWithParam<bool> {};

TEST_P(RecordingTofMap, IsSharedAndRecoveredInEveryChunk) {
  TempDir dir;
  std::mt19937_64 rng(5);
  auto map = std::make_shared<sensors::UnprojectionMap>(
      sensors::pinholeUnprojectionMap(hipnav::testing::testIntrinsics(48, 45), 21.5));
  map->depth_along_ray = GetParam();
  {
    RecordingOptions options;
    options.chunk_max_bytes = 16 * 1024;  // a few frames per chunk
    RecordingWriter writer(dir.path(), options);
    for (int i = 0; i < 30; ++i) EXPECT_TRUE(writer.append("tof", makeFrame(StreamKind::tof, i, i * 33 * kMs, rng, map)));
  }
  RecordingReader reader = RecordingReader::open(dir.path());
  ASSERT_GT(reader.chunkCount(), 5u);
  reader.seek(20 * 33 * kMs);  // decoding starts mid-recording: the chunk carries its own map
  auto record = reader.next();
  ASSERT_TRUE(record);
  const auto& tof = std::get<sensors::TofFrame>(*record->frame);
  EXPECT_EQ(tof.header.sequence, 20u);
  EXPECT_EQ(*tof.unprojection, *map);
  EXPECT_EQ(tof.unprojection->depth_along_ray, GetParam());
}
INSTANTIATE_TEST_SUITE_P(Depth, RecordingTofMap, ::testing::Values(false, true),
                         [](const auto& info) { return info.param ? "AlongTheRay" : "AlongTheAxis"; });

TEST(Recording, SeekFindsTheFirstRecordAtOrAfterATime) {
  TempDir dir;
  const Written written = writeMixed(dir.path(), 60);
  RecordingReader reader = RecordingReader::open(dir.path());
  for (size_t target : {size_t{0}, size_t{1}, size_t{17}, size_t{200}, written.frames.size() - 1}) {
    const std::int64_t t = sensors::headerOf(written.frames[target].second).host_time_ns;
    reader.seek(t);
    auto record = reader.next();
    ASSERT_TRUE(record) << target;
    expectSameFrame(*record->frame, written.frames[target].second);
    reader.seek(t + 1);  // just after it: the following record
    record = reader.next();
    if (target + 1 < written.frames.size()) {
      ASSERT_TRUE(record);
      expectSameFrame(*record->frame, written.frames[target + 1].second);
    } else {
      EXPECT_FALSE(record);
    }
  }
  reader.rewind();
  EXPECT_EQ(sensors::headerOf(*reader.next()->frame).sequence, 0u);
}

TEST(Recording, NeverOverwritesAnExistingRecording) {
  TempDir dir;
  writeMixed(dir.path(), 1);
  EXPECT_THROW(RecordingWriter writer(dir.path()), FileError);
}

TEST(Recording, UnclosedRecordingIsRecoveredByScanning) {
  TempDir dir;
  const std::string full = [&] {
    writeMixed(dir.path(), 30);
    return readFile(dir / kRecordingFileName);
  }();
  // Cut off the index and footer: as if the process died right after the last chunk.
  RecordingReader clean = RecordingReader::openBytes(full, "clean");
  std::string without_index = full;
  const std::string marker("CHNK");
  size_t last_chunk = without_index.rfind(std::string("\x43\x48\x4E\x4B", 4));
  ASSERT_NE(last_chunk, std::string::npos);
  without_index.resize(last_chunk);
  RecordingReader reader = RecordingReader::openBytes(without_index, "cut");
  EXPECT_FALSE(reader.health().closed_cleanly);
  ASSERT_FALSE(reader.health().warnings.empty());
  EXPECT_THAT(reader.health().warnings.back(), HasSubstr("no index"));
  EXPECT_EQ(reader.streams().size(), clean.streams().size());
  size_t count = 0;
  while (reader.next()) ++count;
  EXPECT_EQ(count, 30u * 8u);
}

TEST(Recording, TruncationAtAnyOffsetGivesAPrefixAndAWarningNeverACrash) {
  TempDir dir;
  const Written written = writeMixed(dir.path(), 12);
  const std::string full = readFile(dir / kRecordingFileName);
  size_t previous = 0;
  for (size_t cut = 0; cut < full.size(); cut += 97) {
    const std::string prefix = full.substr(0, cut);
    try {
      RecordingReader reader = RecordingReader::openBytes(prefix, "cut");
      EXPECT_TRUE(reader.health().damaged()) << cut;
      size_t i = 0;
      while (auto record = reader.next()) {
        ASSERT_LT(i, written.frames.size());
        expectSameFrame(*record->frame, written.frames[i].second);  // a prefix, never a wrong frame
        ++i;
      }
      EXPECT_GE(i, previous);  // more data never yields fewer frames
      previous = i;
    } catch (const FormatError& e) {
      EXPECT_LT(cut, 64u) << "only a cut inside the file header may refuse the file: " << e.what();
    }
  }
}

TEST(Recording, CorruptBytesStopReadingAtTheDamagedChunk) {
  TempDir dir;
  const Written written = writeMixed(dir.path(), 20);
  std::string bytes = readFile(dir / kRecordingFileName);
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 200; ++trial) {
    std::string damaged = bytes;
    std::uniform_int_distribution<size_t> where(0, damaged.size() - 1);
    const size_t at = where(rng);
    damaged[at] = static_cast<char>(damaged[at] ^ (1 << (trial % 8)));
    try {
      RecordingReader reader = RecordingReader::openBytes(damaged, "flipped");
      size_t i = 0;
      while (auto record = reader.next()) {
        ASSERT_LT(i, written.frames.size());
        expectSameFrame(*record->frame, written.frames[i].second);
        ++i;
      }
      if (i < written.frames.size()) {
        EXPECT_TRUE(reader.health().damaged()) << "byte " << at;
      }
    } catch (const FormatError&) {
      // The file header itself (or its checksum) was hit.
    }
  }
}

TEST(Recording, ForeignAndFutureFilesAreRefusedClearly) {
  TempDir dir;
  writeFile(dir / "x.hnrec", "this is not a recording, but it is long enough");
  try {
    RecordingReader::open(dir / "x.hnrec");
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_THAT(e.what(), HasSubstr("not a hipnav recording"));
  }
  writeMixed(dir / "rec", 1);
  std::string bytes = readFile(dir / "rec" / kRecordingFileName);
  bytes[8] = 3;  // format version 3
  try {
    RecordingReader::openBytes(bytes, "future");
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_THAT(e.what(), HasSubstr("format version 3 is not supported (this hipnav reads 1 to 2)"));
  }
  EXPECT_THROW(RecordingReader::open(dir / "nothing"), FileError);
}

TEST(Recording, StreamKindMustStayTheSame) {
  TempDir dir;
  std::mt19937_64 rng(1);
  RecordingWriter writer(dir.path());
  writer.append("a", makeFrame(StreamKind::depth, 0, 0, rng));
  EXPECT_THROW(writer.append("a", makeFrame(StreamKind::color, 1, 1, rng)), InvalidInput);
}

TEST(Recording, UnrecordableFramesAreRefusedWithoutHarmingTheRest) {
  TempDir dir;
  std::mt19937_64 rng(2);
  {
    RecordingWriter writer(dir.path());
    EXPECT_TRUE(writer.append("depth", makeFrame(StreamKind::depth, 0, 0, rng)));
    auto tof = std::get<sensors::TofFrame>(makeFrame(StreamKind::tof, 0, 1, rng));
    tof.unprojection = nullptr;
    EXPECT_THROW(writer.append("tof", tof), InvalidInput);
    auto pose = std::get<sensors::PoseRecord>(makeFrame(StreamKind::pose, 0, 2, rng));
    pose.status = std::string(300, 'x');
    EXPECT_THROW(writer.append("pose", pose), InvalidInput);
    auto depth = std::get<sensors::DepthFrame>(makeFrame(StreamKind::depth, 1, 3, rng));
    depth.depth_mm.data.pop_back();  // pixel count no longer matches the size
    EXPECT_THROW(writer.append("depth", depth), InvalidInput);
    EXPECT_TRUE(writer.append("depth", makeFrame(StreamKind::depth, 2, 4, rng)));
  }
  RecordingReader reader = RecordingReader::open(dir.path());
  EXPECT_FALSE(reader.health().damaged());
  std::vector<std::uint64_t> sequences;
  while (auto record = reader.next()) sequences.push_back(sensors::headerOf(*record->frame).sequence);
  EXPECT_EQ(sequences, (std::vector<std::uint64_t>{0, 2}));
}

TEST(Recording, OptionsAreValidated) {
  RecordingOptions options;
  options.zstd_level = 0;
  EXPECT_THROW(options.validate(), InvalidInput);
  options = {};
  options.metadata_json = "{oops";
  EXPECT_THROW(options.validate(), InvalidInput);
}

}  // namespace
}  // namespace hipnav::session
