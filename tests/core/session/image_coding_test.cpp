// Format version 2's image codings: depth and ToF images as row deltas come back bit for bit (the extremes and the
// wrap-around included) and store smaller than raw rows; colour as JPEG keeps the quality its declaration states
// and the image within it; version-1 files still read; a JPEG or delta record that does not fit is refused.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "base/error.h"
#include "session/byte_io.h"
#include "session/image_coding.h"
#include "session/recording.h"
#include "sim/operating_room.h"
#include "sim/scenario.h"
#include "support/temp_dir.h"

namespace hipnav::session {
namespace {

using hipnav::testing::sourceDir;
using hipnav::testing::TempDir;

// The simulator's depth and colour frames: what the codings are for.
struct Frames {
  std::vector<sensors::DepthFrame> depth;
  std::vector<sensors::ColorFrame> color;
  Frames() {
    sim::Scenario scenario = sim::loadScenario(sourceDir() / "resources/scenarios/register-depth.json", sourceDir() / "resources").scenario;
    scenario.color_camera.enabled = true;
    sim::OperatingRoom room(scenario);
    for (std::uint64_t i = 0; i < 6; ++i) {
      depth.push_back(room.renderDepth(i));
      color.push_back(room.renderColor(i));
    }
  }
};
const Frames& frames() {
  static const Frames f;
  return f;
}

std::uint64_t record(const std::filesystem::path& dir, const RecordingOptions& options) {
  RecordingWriter writer(dir, options);
  for (std::size_t i = 0; i < frames().depth.size(); ++i) {
    writer.append("depth", frames().depth[i]);
    writer.append("color", frames().color[i]);
  }
  writer.close();
  return writer.statistics().stored_bytes;
}

double psnr(const sensors::ImageU8& a, const sensors::ImageU8& b) {
  double sq = 0;
  for (std::size_t i = 0; i < a.data.size(); ++i) sq += std::pow(double(a.data[i]) - double(b.data[i]), 2);
  return 10 * std::log10(255.0 * 255.0 / (sq / double(a.data.size())));
}

TEST(ImageCoding, Delta16IsLosslessForEveryValueAndChannelCount) {
  std::mt19937 rng(5);
  for (const int channels : {1, 2, 3}) {
    sensors::ImageU16 image(37, 11, channels);
    for (auto& v : image.data) v = static_cast<std::uint16_t>(rng());
    image.data[0] = 65535;
    image.data[1] = 0;  // the largest step down and up: wraps around
    image.data[2] = 65535;
    std::string bytes;
    detail::ByteWriter out(bytes);
    detail::putDelta16(image, out);
    detail::ByteReader in(bytes);
    EXPECT_EQ(detail::getDelta16(in), image) << channels << " channels";
    EXPECT_EQ(in.remaining(), 0u);
  }
  std::string cut;
  detail::ByteWriter out(cut);
  detail::putDelta16(sensors::ImageU16(8, 8), out);
  cut.resize(cut.size() - 1);
  detail::ByteReader in(cut);
  EXPECT_THROW(detail::getDelta16(in), detail::DecodeError);
}

TEST(ImageCoding, DepthAsDeltasComesBackBitForBitAndStoresSmaller) {
  TempDir a, b;
  RecordingOptions raw;
  raw.depth_delta = false;
  const std::uint64_t raw_bytes = record(a.path(), raw);
  const std::uint64_t delta_bytes = record(b.path(), RecordingOptions{});
  RecordingReader reader = RecordingReader::open(b.path());
  EXPECT_EQ(reader.formatVersion(), 2);
  for (const auto& s : reader.streams()) {
    EXPECT_EQ(s.coding.image, s.info.name == "depth" ? ImageCoding::delta16 : ImageCoding::raw) << s.info.name;
  }
  std::size_t i = 0;
  while (auto r = reader.next()) {
    if (r->stream != "depth") continue;
    EXPECT_TRUE(std::get<sensors::DepthFrame>(*r->frame).depth_mm == frames().depth[i++].depth_mm);
  }
  EXPECT_EQ(i, frames().depth.size());
  EXPECT_LT(delta_bytes, raw_bytes);
}

TEST(ImageCoding, ColourAsJpegKeepsItsQualityAndTheImage) {
  TempDir raw_dir, jpeg_dir;
  const std::uint64_t raw_bytes = record(raw_dir.path(), RecordingOptions{});
  RecordingOptions options;
  options.color_jpeg_quality = 90;
  const std::uint64_t jpeg_bytes = record(jpeg_dir.path(), options);
  RecordingReader reader = RecordingReader::open(jpeg_dir.path());
  for (const auto& s : reader.streams()) {
    if (s.info.name != "color") continue;
    EXPECT_EQ(s.coding, (StreamCoding{ImageCoding::jpeg, 90}));
  }
  std::size_t i = 0;
  while (auto r = reader.next()) {
    if (r->stream != "color") continue;
    const auto& got = std::get<sensors::ColorFrame>(*r->frame);
    const auto& want = frames().color[i++];
    ASSERT_EQ(got.rgb.width, want.rgb.width);
    ASSERT_EQ(got.rgb.channels, 3);
    EXPECT_GT(psnr(got.rgb, want.rgb), 36.0) << "colour frame " << i;  // and R, G, B in their places:
    EXPECT_NEAR(double(got.rgb.at(240, 320, 0)), double(want.rgb.at(240, 320, 0)), 12);
    EXPECT_NEAR(double(got.rgb.at(240, 320, 2)), double(want.rgb.at(240, 320, 2)), 12);
    EXPECT_EQ(got.intrinsics, want.intrinsics);
    EXPECT_EQ(got.header, want.header);
  }
  EXPECT_EQ(i, frames().color.size());
  EXPECT_LT(jpeg_bytes * 3, raw_bytes);
  options.color_jpeg_quality = 101;
  EXPECT_THROW(RecordingWriter(jpeg_dir / "bad", options), InvalidInput);
}

TEST(ImageCoding, AJpegThatDoesNotDecodeToItsSizeIsRefused) {
  sensors::ImageU8 image(16, 8, 3, 100);
  std::string bytes;
  detail::ByteWriter out(bytes);
  detail::putJpeg(image, 90, out);
  std::string wrong = bytes;
  wrong[0] = 17;  // the declared width
  detail::ByteReader in(wrong);
  EXPECT_THROW(detail::getJpeg(in), detail::DecodeError);
  std::string garbage = bytes;
  for (std::size_t i = 20; i < garbage.size(); ++i) garbage[i] = 'x';
  detail::ByteReader in2(garbage);
  EXPECT_THROW(detail::getJpeg(in2), detail::DecodeError);
}

TEST(ImageCoding, VersionOneFilesStillRead) {
  RecordingReader reader = RecordingReader::open(sourceDir() / "tests/fuzz/corpus/recording/closed");
  EXPECT_EQ(reader.formatVersion(), 1);
  std::size_t n = 0;
  while (reader.next()) ++n;
  EXPECT_GT(n, 0u);
  EXPECT_FALSE(reader.health().damaged());
}

}  // namespace
}  // namespace hipnav::session
