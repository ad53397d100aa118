// .oni files through OpenNI2's own Recorder and player: a hipnav recording exported plays back in OpenNI2's player
// (read here with the plain OpenNI2 API, not through hipnav's source) with every frame, its pixels and its times;
// imported again it equals the original; Debian's doubled file length is cut; files OpenNI2 cannot play and
// recordings the format cannot hold fail with the reason and leave nothing behind.
#include <OpenNI.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <thread>

#include "base/error.h"
#include "devices/openni2/oni_file.h"
#include "devices/openni2/openni2_library.h"
#include "session/recording.h"
#include "sim/scenario.h"
#include "sim/sim_source.h"
#include "support/temp_dir.h"

namespace hipnav::devices::openni2 {
namespace {

using hipnav::testing::sourceDir;
using ::testing::HasSubstr;

// 1 s of register-depth with its colour camera: 30 depth and 30 colour frames, recorded as `sim` records them.
void recordScenario(const std::filesystem::path& out, double duration_s = 1.0) {
  sim::Scenario scenario = sim::loadScenario(sourceDir() / "resources/scenarios/register-depth.json", sourceDir() / "resources").scenario;
  scenario.color_camera.enabled = true;
  scenario.color_camera.samples_per_pixel = 1;
  scenario.duration_s = duration_s;
  sim::SimSource source(scenario, {/*realtime=*/false});
  session::RecordingWriter writer(out);
  for (const auto& s : source.streams()) writer.addStream(s);
  auto queue = source.subscribeAll(8, sensors::Overflow::block);
  source.start();
  while (auto item = queue->pop(std::chrono::seconds(20))) writer.append(item->stream, *item->frame);
  source.stop();
  writer.close();
}

std::map<std::string, std::vector<sensors::FramePtr>> framesOf(const std::filesystem::path& recording) {
  std::map<std::string, std::vector<sensors::FramePtr>> frames;
  session::RecordingReader reader = session::RecordingReader::open(recording);
  while (auto record = reader.next()) frames[record->stream].push_back(record->frame);
  return frames;
}

std::string bytesOf(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

struct Exported {
  hipnav::testing::TempDir dir;
  std::filesystem::path recording = dir / "rec";
  std::filesystem::path oni = dir / "session.oni";
  OniExportSummary summary;
  Exported() {
    recordScenario(recording);
    summary = exportOni(recording, oni);
  }
};

TEST(OniExport, WritesEveryFrameAndCutsDebiansZeroPadding) {
  Exported e;
  EXPECT_EQ(e.summary.frames.at("depth"), 30u);
  EXPECT_EQ(e.summary.frames.at("color"), 30u);
  // Debian's 2.2.0.33 doubles the file (pinned: a fixed OpenNI2 would write it right, and nothing is cut then).
  EXPECT_TRUE(e.summary.padding_repaired);
  const std::string bytes = bytesOf(e.oni);
  EXPECT_EQ(bytes.size(), e.summary.bytes);
  ASSERT_GE(bytes.size(), 52u);
  EXPECT_EQ(bytes.substr(0, 4), "NI10");
  std::uint32_t magic = 0, type = 0;
  std::memcpy(&magic, bytes.data() + bytes.size() - 28, 4);
  std::memcpy(&type, bytes.data() + bytes.size() - 24, 4);
  EXPECT_EQ(magic, 0x0052494Eu) << "the file ends with its END record";
  EXPECT_EQ(type, 0x0Bu);
  EXPECT_FALSE(repairOniPadding(e.oni)) << "a repaired file is left alone";
  EXPECT_FALSE(std::filesystem::exists(e.oni.string() + ".part"));
}

// The target: OpenNI2's own player gives the frame count, the timestamps (from 0: the Recorder's) and the pixels.
TEST(OniExport, PlaysBackInOpenni2sOwnPlayer) {
  Exported e;
  const auto original = framesOf(e.recording);
  acquireOpenni2();
  {
    openni::Device device;
    ASSERT_EQ(device.open(e.oni.c_str()), openni::STATUS_OK) << openni::OpenNI::getExtendedError();
    ASSERT_TRUE(device.isFile());
    openni::PlaybackControl* playback = device.getPlaybackControl();
    playback->setSpeed(-1);
    playback->setRepeatEnabled(false);
    openni::VideoStream depth, color;
    ASSERT_EQ(depth.create(device, openni::SENSOR_DEPTH), openni::STATUS_OK);
    ASSERT_EQ(color.create(device, openni::SENSOR_COLOR), openni::STATUS_OK);
    EXPECT_EQ(playback->getNumberOfFrames(depth), 30);
    EXPECT_EQ(playback->getNumberOfFrames(color), 30);
    EXPECT_EQ(depth.getVideoMode().getPixelFormat(), openni::PIXEL_FORMAT_DEPTH_1_MM);
    EXPECT_EQ(color.getVideoMode().getPixelFormat(), openni::PIXEL_FORMAT_RGB888);
    const auto& k = std::get<sensors::DepthFrame>(*original.at("depth")[0]).intrinsics;
    EXPECT_NEAR(k.width / (2 * std::tan(double(depth.getHorizontalFieldOfView()) / 2)), k.fx, 1e-3) << "the focal length in the file's fov";
    depth.start();
    color.start();
    openni::VideoStream* streams[] = {&depth, &color};
    std::map<std::string, int> read;
    for (int n = 0; n < 60; ++n) {
      int ready = -1;
      ASSERT_EQ(openni::OpenNI::waitForAnyStream(streams, 2, &ready, 5000), openni::STATUS_OK) << "frame " << n;
      openni::VideoFrameRef frame;
      ASSERT_EQ(streams[ready]->readFrame(&frame), openni::STATUS_OK);
      const std::string name = ready == 0 ? "depth" : "color";
      const int i = read[name]++;
      const auto& want = *original.at(name).at(std::size_t(i));
      const auto& header = sensors::headerOf(want);
      const auto& first = sensors::headerOf(*original.at(name)[0]);
      EXPECT_EQ(frame.getFrameIndex(), i + 1);
      EXPECT_NEAR(double(frame.getTimestamp()), double(header.device_time_ns - first.device_time_ns) * 1e-3, 1.0) << name << ' ' << i;
      if (name == "depth") {
        const auto& d = std::get<sensors::DepthFrame>(want).depth_mm;
        ASSERT_EQ(frame.getDataSize(), int(d.data.size() * 2));
        EXPECT_EQ(std::memcmp(frame.getData(), d.data.data(), d.data.size() * 2), 0) << "depth " << i;
      } else {
        const auto& c = std::get<sensors::ColorFrame>(want).rgb;
        ASSERT_EQ(frame.getDataSize(), int(c.data.size()));
        EXPECT_EQ(std::memcmp(frame.getData(), c.data.data(), c.data.size()), 0) << "colour " << i;
      }
    }
    EXPECT_EQ(read["depth"], 30);
    EXPECT_EQ(read["color"], 30);
    // Closed as Openni2Source closes a file (source.cpp, closeStreamsAndDevice): Debian's player races otherwise.
    depth.stop();
    color.stop();
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    device.close();
    depth.destroy();
    color.destroy();
  }
  releaseOpenni2();
}

TEST(OniImport, RoundTripsAnExport) {
  Exported e;
  const OniImportSummary summary = importOni(e.oni, e.dir / "back");
  EXPECT_EQ(summary.frames.at("depth"), 30u);
  EXPECT_EQ(summary.frames.at("color"), 30u);
  const auto original = framesOf(e.recording), back = framesOf(e.dir / "back");
  for (const std::string name : {"depth", "color"}) {
    ASSERT_EQ(back.at(name).size(), original.at(name).size());
    const auto t0 = sensors::headerOf(*original.at(name)[0]).device_time_ns;
    for (std::size_t i = 0; i < back.at(name).size(); ++i) {
      const auto& b = sensors::headerOf(*back.at(name)[i]);
      const auto& o = sensors::headerOf(*original.at(name)[i]);
      EXPECT_EQ(b.sequence, o.sequence);
      EXPECT_NEAR(double(b.device_time_ns), double(o.device_time_ns - t0), 1000);
      if (name == "depth")
        EXPECT_TRUE(std::get<sensors::DepthFrame>(*back.at(name)[i]).depth_mm == std::get<sensors::DepthFrame>(*original.at(name)[i]).depth_mm);
      else
        EXPECT_TRUE(std::get<sensors::ColorFrame>(*back.at(name)[i]).rgb == std::get<sensors::ColorFrame>(*original.at(name)[i]).rgb);
    }
  }
  // Twice from the start: the file reopened, never sought (seek crashes Debian's player).
  const OniImportSummary again = importOni(e.oni, e.dir / "again");
  EXPECT_EQ(again.frames, summary.frames);
}

TEST(OniImport, AFileOpenni2CannotPlayIsRefusedWithTheReason) {
  Exported e;
  const std::string bytes = bytesOf(e.oni);
  auto write = [&](const std::string& name, const std::string& content) {
    std::ofstream(e.dir / name, std::ios::binary) << content;
    return e.dir / name;
  };
  std::string bad_magic = bytes;
  bad_magic[0] = 'X';
  for (const auto& [file, content] : {std::pair{"magic.oni", bad_magic}, std::pair{"cut.oni", bytes.substr(0, bytes.size() / 3)},
                                       std::pair{"empty.oni", std::string()}}) {
    const auto path = write(file, content);
    try {
      importOni(path, e.dir / (std::string(file) + ".rec"));
      ADD_FAILURE() << file << " was imported";
    } catch (const FileError& error) {
      EXPECT_THAT(error.what(), HasSubstr(file));
      EXPECT_THAT(error.what(), HasSubstr("OpenNI2 cannot play it"));
    }
  }
}

TEST(OniExport, ARecordingTheFormatCannotHoldIsRefusedAndLeavesNoFile) {
  hipnav::testing::TempDir dir;
  {
    session::RecordingWriter writer(dir / "rec");
    sensors::DepthFrame depth{{0, 0, 0}, sensors::ImageU16(64, 48, 1, 700), {64, 48, 60, 60, 31.5, 23.5, {}}};
    writer.append("depth", depth);
    depth.header = {1, 33'333'333, 33'333'333};
    depth.depth_mm.at(10, 10) = 65535;
    writer.append("depth", depth);
    writer.close();
  }
  try {
    exportOni(dir / "rec", dir / "out.oni");
    FAIL() << "exported";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("65535"));
    EXPECT_THAT(e.what(), HasSubstr("frame 1 of 'depth'"));
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "out.oni"));
  EXPECT_FALSE(std::filesystem::exists(dir / "out.oni.part"));
}

}  // namespace
}  // namespace hipnav::devices::openni2
