// The simulator's depth camera through the real libOpenNI2: the driver plugin loads from the build's private driver
// folder, and Openni2Source reading it gets the simulator's own frames bit for bit (pixels, indices, times), the
// intrinsics from the fields of view, and for an unplugged or stalled camera named statuses, then the camera back.
// The manual pace makes every frame arrive whatever the machine's load; the stall test steps the source's clock.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <map>

#include <nlohmann/json.hpp>

#include "base/error.h"
#include "devices/openni2/openni2_library.h"
#include "devices/openni2/sim_driver/sim_camera.h"
#include "devices/openni2/source.h"
#include "sim/scenario.h"
#include "sim/sim_source.h"
#include "support/temp_dir.h"

namespace hipnav::devices::openni2 {
namespace {

using hipnav::testing::sourceDir;
using ::testing::HasSubstr;

// register-depth with its colour camera on, for 2 s: both sensors of an Xtion-like camera.
std::filesystem::path writeScenario(const hipnav::testing::TempDir& dir, double duration_s = 2) {
  nlohmann::json scenario = nlohmann::json::parse(std::ifstream(sourceDir() / "resources/scenarios/register-depth.json"));
  scenario["duration_s"] = duration_s;
  scenario["color_camera"] = {{"enabled", true}, {"rate_hz", 30}, {"samples_per_pixel", 1}};
  const auto file = dir / "camera.json";
  std::ofstream(file) << scenario.dump(2);
  return file;
}

std::string simUri(const std::filesystem::path& scenario, const std::string& query) {
  return std::string(kSimUriScheme) + scenario.string() + "?resources=" + (sourceDir() / "resources").string() + "&" + query;
}

// Every frame the source publishes, in order (a lossless subscription: the manual pace waits for the reader).
std::vector<sensors::StreamFrame> readAll(Openni2Source& source, std::size_t count) {
  auto queue = source.subscribeAll(8, sensors::Overflow::block);
  source.start();
  std::vector<sensors::StreamFrame> frames;
  while (frames.size() < count)
    if (auto item = queue->pop(std::chrono::seconds(20))) frames.push_back(std::move(*item));
    else break;
  source.stop();
  return frames;
}

TEST(Openni2Library, LoadsTheSimulatorsDriverFromTheBuildsPrivateFolder) {
  EXPECT_TRUE(simulatorDriverAvailable()) << openni2DriverFolder();
  EXPECT_EQ(openni2DriverFolder().parent_path().parent_path().filename(), "openni2");
  EXPECT_THAT(openni2Drivers(), ::testing::Contains("libHipnavSim.so.0"));
  EXPECT_THAT(openni2Drivers(), ::testing::Not(::testing::Contains("libDummyDevice.so.0")));
}

TEST(SimCameraUri, ParsesItsKeysAndNamesWhatIsWrong) {
  const SimCameraUri uri = parseSimCameraUri("hipnav-sim:///data/a%20b.json?pace=manual&unplug_at=2.5&replug_after=1&stall_at=1&stall_for=0.5");
  EXPECT_EQ(uri.scenario, "/data/a b.json");
  EXPECT_TRUE(uri.manual);
  EXPECT_EQ(*uri.unplug_at_s, 2.5);
  EXPECT_EQ(*uri.replug_after_s, 1);
  EXPECT_EQ(*uri.stall_at_s, 1);
  EXPECT_EQ(uri.stall_for_s, 0.5);
  auto fails = [](const std::string& text, const std::string& what) {
    try {
      parseSimCameraUri(text);
      ADD_FAILURE() << text << " was accepted";
    } catch (const InvalidInput& e) {
      EXPECT_THAT(e.what(), HasSubstr(what)) << text;
    }
  };
  fails("hipnav-sim://relative.json", "absolute path");
  fails("hipnav-sim:///a.json?pace=slow", "pace=slow");
  fails("hipnav-sim:///a.json?unplug_at=-1", "unplug_at=-1");
  fails("hipnav-sim:///a.json?colour=1", "unknown key 'colour'");
  fails("hipnav-sim:///a.json?replug_after=1", "replug_after needs unplug_at");
  fails("hipnav-sim:///a%2.json", "two hexadecimal digits");
}

TEST(Openni2Source, AnUnknownDeviceIsAnErrorWithOpenni2sReason) {
  try {
    Openni2Source source(parseOpenni2Spec("openni2:no-such-camera"));
    FAIL() << "opened";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("cannot open no-such-camera"));
  }
  hipnav::testing::TempDir dir;
  try {
    Openni2Source source(parseOpenni2Spec("openni2:" + std::string(kSimUriScheme) + (dir / "missing.json").string()));
    FAIL() << "opened";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("missing.json"));
  }
}

// The target: frames through the driver are the simulator's, bit for bit.
TEST(Openni2Source, TheSimulatorsCameraGivesTheSimulatorsFramesBitForBit) {
  hipnav::testing::TempDir dir;
  const auto scenario_file = writeScenario(dir);
  Openni2Source source(parseOpenni2Spec("openni2:" + simUri(scenario_file, "pace=manual")));
  const Openni2DeviceInfo info = source.deviceInfo();
  EXPECT_EQ(info.vendor, "hipnav");
  EXPECT_FALSE(info.file);
  EXPECT_FALSE(info.depth_registered_to_color);
  EXPECT_FALSE(info.cam_from_cam_rgb);  // not registered and no calibration file: unknown
  ASSERT_EQ(source.streams().size(), 2u);
  const auto frames = readAll(source, 60);
  ASSERT_EQ(frames.size(), 60u);

  sim::Scenario scenario = sim::loadScenario(scenario_file, sourceDir() / "resources").scenario;
  sim::SimSource sim(scenario, {/*realtime=*/false});
  auto queue = sim.subscribeAll(8, sensors::Overflow::block);
  sim.start();
  for (const auto& got : frames) {
    auto want = queue->pop(std::chrono::seconds(20));
    while (want && want->stream != "depth" && want->stream != "color") want = queue->pop(std::chrono::seconds(20));  // its headset
    ASSERT_TRUE(want);
    ASSERT_EQ(got.stream, want->stream);
    const auto& g = sensors::headerOf(*got.frame);
    const auto& w = sensors::headerOf(*want->frame);
    EXPECT_EQ(g.sequence, w.sequence);
    EXPECT_NEAR(double(g.device_time_ns), double(w.device_time_ns), 500) << "microseconds, rounded";
    if (got.stream == "depth") {
      const auto& gd = std::get<sensors::DepthFrame>(*got.frame);
      const auto& wd = std::get<sensors::DepthFrame>(*want->frame);
      EXPECT_TRUE(gd.depth_mm == wd.depth_mm) << "depth frame " << g.sequence;
      EXPECT_NEAR(gd.intrinsics.fx, wd.intrinsics.fx, 1e-3);
      EXPECT_NEAR(gd.intrinsics.fy, wd.intrinsics.fy, 1e-3);
      EXPECT_EQ(gd.intrinsics.cx, wd.intrinsics.cx);
      EXPECT_EQ(gd.intrinsics.cy, wd.intrinsics.cy);
    } else {
      const auto& gc = std::get<sensors::ColorFrame>(*got.frame);
      const auto& wc = std::get<sensors::ColorFrame>(*want->frame);
      EXPECT_TRUE(gc.rgb == wc.rgb) << "colour frame " << g.sequence;
      EXPECT_NEAR(gc.intrinsics.fx, wc.intrinsics.fx, 1e-3);
    }
  }
  sim.stop();
  for (const auto& s : source.statuses()) EXPECT_EQ(s.dropped, 0u) << s.name;
}

TEST(Openni2Source, ACalibrationFileWinsOverTheFieldsOfView) {
  hipnav::testing::TempDir dir;
  DepthCameraCalibration calibration;
  calibration.depth = sensors::PinholeIntrinsics{640, 480, 571.25, 570.75, 321.5, 238.25, {0.01, -0.02, 0, 0, 0}};
  calibration.cam_from_cam_rgb = geometry::Rigid3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(25, 0.5, -1));
  saveDepthCameraCalibration(calibration, dir / "xtion.json");
  Openni2SourceOptions options = parseOpenni2Spec("openni2:" + simUri(writeScenario(dir), "pace=manual"));
  options.calibration = loadDepthCameraCalibration(dir / "xtion.json");
  options.color = false;
  {
    Openni2Source source(options);
    EXPECT_EQ(*source.deviceInfo().depth_intrinsics, *calibration.depth);
    EXPECT_TRUE(source.deviceInfo().cam_from_cam_rgb->isApprox(*calibration.cam_from_cam_rgb));
    const auto frames = readAll(source, 1);
    ASSERT_EQ(frames.size(), 1u);
    EXPECT_EQ(std::get<sensors::DepthFrame>(*frames[0].frame).intrinsics, *calibration.depth);
  }

  calibration.depth->width = 320;
  saveDepthCameraCalibration(calibration, dir / "qvga.json");
  options.calibration = loadDepthCameraCalibration(dir / "qvga.json");
  EXPECT_THROW(
      try { Openni2Source wrong(options); } catch (const Error& e) {
        EXPECT_THAT(e.what(), HasSubstr("intrinsics are for 320x480"));
        throw;
      },
      Error);
}

// Unplugged at 1 s, back 2 s later (of wall time: long beside the waits, which are bounds on a hang): lost with the
// reason, reopened, frames going on after the unplugged span.
TEST(Openni2Source, AnUnpluggedCameraIsLostThenReopenedWhenItComesBack) {
  hipnav::testing::TempDir dir;
  Openni2SourceOptions options = parseOpenni2Spec("openni2:" + simUri(writeScenario(dir), "pace=manual&unplug_at=1&replug_after=2"));
  options.color = false;
  options.reopen_interval_s = 0.05;
  Openni2Source source(options);
  auto queue = source.subscribe("depth", 64, sensors::Overflow::block);
  source.start();
  std::vector<std::uint64_t> sequences;
  ASSERT_TRUE(source.waitForStatuses([](const auto& s) { return s[0].status == "lost"; }, 20));
  const auto lost = source.statuses()[0];
  EXPECT_THAT(lost.reason, HasSubstr("unplugged"));
  ASSERT_TRUE(source.waitForStatuses([](const auto& s) { return s[0].openings == 2 && s[0].status == "ok"; }, 20))
      << source.statuses()[0].status << ": " << source.statuses()[0].reason << " (" << source.statuses()[0].openings << " openings)";
  while (auto item = queue->pop(std::chrono::milliseconds(0))) sequences.push_back(sensors::headerOf(*item->frame).sequence);
  source.stop();
  ASSERT_GE(sequences.size(), 31u);
  for (std::size_t i = 0; i < 30; ++i) EXPECT_EQ(sequences[i], i);  // 0 .. 29: before 1 s
  EXPECT_EQ(sequences[30], 90u) << "the first frame at or after 3 s";
}

// A stream that stalls at 1 s (for 3 s of wall time, long beside the checks, which step the source's clock): lost
// once 200 ms have passed on that clock since its last frame (not 199 ms), ok again with the first frame after.
TEST(Openni2Source, AStalledStreamIsLostAfterTwoHundredMillisecondsOnItsClock) {
  hipnav::testing::TempDir dir;
  std::atomic<std::int64_t> clock{5'000'000'000};
  Openni2SourceOptions options = parseOpenni2Spec("openni2:" + simUri(writeScenario(dir), "pace=manual&stall_at=1&stall_for=3"));
  options.color = false;
  options.clock_ns = [&clock] { return clock.load(); };
  Openni2Source source(options);
  auto queue = source.subscribe("depth", 64, sensors::Overflow::block);
  source.start();
  for (std::uint64_t i = 0; i < 30; ++i) {
    auto item = queue->pop(std::chrono::seconds(20));
    ASSERT_TRUE(item);
    EXPECT_EQ(sensors::headerOf(*item->frame).sequence, i);
  }
  EXPECT_EQ(queue->size(), 0u) << "a frame inside the stall";
  EXPECT_EQ(source.statuses()[0].status, "ok");
  clock += 199'000'000;
  EXPECT_EQ(source.statuses()[0].status, "ok");
  clock += 1'000'000;
  EXPECT_EQ(source.statuses()[0].status, "lost");
  EXPECT_THAT(source.statuses()[0].reason, HasSubstr("no frame for 200 ms"));
  EXPECT_EQ(source.deviceStatuses()[0].status, "lost");
  auto after = queue->pop(std::chrono::seconds(20));
  ASSERT_TRUE(after);
  EXPECT_EQ(sensors::headerOf(*after->frame).sequence, 120u) << "the first frame at or after 4 s";
  EXPECT_EQ(source.statuses()[0].status, "ok");
  EXPECT_EQ(source.statuses()[0].dropped, 90u);
  source.stop();
}

}  // namespace
}  // namespace hipnav::devices::openni2
