// The live simulator source: its frames equal the offline renders, and a recording of it replays them exactly.
#include "sim/sim_source.h"

#include <gtest/gtest.h>

#include <set>

#include "base/error.h"
#include "session/recording.h"
#include "session/session_recorder.h"
#include "support/frames.h"
#include "support/temp_dir.h"

namespace hipnav::sim {
namespace {

using namespace std::chrono_literals;

TEST(SimSource, LiveFramesEqualOfflineRendersAndTheirRecording) {
  hipnav::testing::TempDir dir;
  Scenario scenario = defaultScenario(hipnav::testing::sourceDir() / "resources");
  scenario.motion.kind = MotionSpec::Kind::gentle;
  SimSource source(scenario, {true, 0.4});
  auto queue = source.subscribeAll(64, sensors::Overflow::block);
  std::vector<sensors::StreamFrame> live;
  {
    session::RecordingWriter writer(dir / "rec");
    source.start();
    while (auto item = queue->pop(10s)) {
      writer.append(item->stream, *item->frame);
      live.push_back(*item);
    }
    source.stop();
  }
  EXPECT_EQ(source.state(), sensors::SourceState::finished);
  ASSERT_GE(live.size(), 6u);  // some frames may be skipped when rendering falls behind on a busy machine

  OperatingRoom offline(scenario);
  std::set<std::string> seen;
  for (const auto& item : live) {
    const std::uint64_t sequence = sensors::headerOf(*item.frame).sequence;
    const sensors::Frame expected = item.stream == "tof"     ? sensors::Frame(offline.renderTof(sequence))
                                    : item.stream == "depth" ? sensors::Frame(offline.renderDepth(sequence))
                                    : item.stream == "color" ? sensors::Frame(offline.renderColor(sequence))
                                    : item.stream == "pv"    ? sensors::Frame(offline.renderPv(sequence))
                                    : item.stream == "headset" ? sensors::Frame(offline.renderHeadset(sequence))
                                                             : sensors::Frame(offline.renderRobot(sequence));
    sensors::Frame got = *item.frame;
    sensors::headerOf(got).host_time_ns = sensors::headerOf(expected).host_time_ns;  // live: the wall clock
    hipnav::testing::expectSameFrame(got, expected);
    seen.insert(item.stream);
  }
  EXPECT_EQ(seen, (std::set<std::string>{"tof", "depth", "color", "pv", "headset", "robot"}));

  session::RecordingReader reader = session::RecordingReader::open(dir / "rec");
  size_t i = 0;
  while (auto record = reader.next()) {
    ASSERT_LT(i, live.size());
    EXPECT_EQ(record->stream, live[i].stream);
    hipnav::testing::expectSameFrame(*record->frame, *live[i].frame);
    ++i;
  }
  EXPECT_EQ(i, live.size());
}

TEST(SimSource, ASessionRecorderKeepsEveryPublishedFrame) {
  hipnav::testing::TempDir dir;
  Scenario scenario = defaultScenario(hipnav::testing::sourceDir() / "resources");
  scenario.stereo.enabled = true;
  SimSource source(scenario, {true, 0.5});
  session::SessionRecorder recorder(source, dir / "rec");
  source.start();
  while (source.state() == sensors::SourceState::running) std::this_thread::sleep_for(10ms);
  recorder.stop();
  std::uint64_t published = 0;
  for (const auto& stream : source.streams()) published += source.statistics(stream.name).published;
  EXPECT_EQ(recorder.statistics().frames + recorder.statistics().dropped, published);
  EXPECT_EQ(recorder.statistics().dropped, 0u);
  session::RecordingReader reader = session::RecordingReader::open(dir / "rec");
  EXPECT_TRUE(reader.health().closed_cleanly);
  std::uint64_t frames = 0;
  for (const auto& s : reader.streams()) frames += s.frames;
  EXPECT_EQ(frames, recorder.statistics().frames);
  EXPECT_EQ(reader.streams().size(), source.streams().size());
}

TEST(SimSource, StreamsFollowTheScenario) {
  Scenario scenario = defaultScenario(hipnav::testing::sourceDir() / "resources");
  std::vector<std::string> names;
  for (const auto& s : SimSource(scenario).streams()) names.push_back(s.name);
  EXPECT_EQ(names, (std::vector<std::string>{"tof", "depth", "color", "pv", "headset", "robot"}));
  scenario.depth_camera.enabled = scenario.color_camera.enabled = scenario.pv_camera.enabled = false;
  scenario.robot.enabled = false;
  scenario.headset.pose_rate_hz = 0;
  scenario.tof.rate_hz = 23;  // a HoloLens 1 that drops depth frames
  SimSource source(scenario);
  const auto streams = source.streams();
  ASSERT_EQ(streams.size(), 1u);
  EXPECT_EQ(streams[0].name, "tof");
  EXPECT_DOUBLE_EQ(streams[0].nominal_rate_hz, 23.0);
  EXPECT_DOUBLE_EQ(source.frameTime("tof", 23), 1.0);
  EXPECT_THROW(source.frameTime("depth", 0), InvalidInput);
}

// The operator's voice: the drill's calibration as the pivot and the spin start and the spin ends, then a touch in
// the middle of each rest on a fiducial; every command once, in time order, at the stream's frame times.
TEST(SimSource, TheOperatorSaysTheDrillCalibrationThenTheTouches) {
  const LoadedScenario loaded = loadScenario(hipnav::testing::sourceDir() / "resources/scenarios/navigate-ir.json",
                                             hipnav::testing::sourceDir() / "resources");
  const Scenario& s = loaded.scenario;
  SimSource source(s, {.realtime = false, .duration_s = 0});
  OperatingRoom room(s);
  const std::vector<OperatingRoom::VoiceCommand> voice = room.voiceCommands();
  std::vector<std::string> said;
  for (const auto& v : voice) said.push_back(v.command);
  EXPECT_EQ(said, (std::vector<std::string>{"pivot", "spin", "calibrated", "touch", "touch", "touch", "touch"}));
  const double spin_at = s.drill.prepare_s + s.drill.pivot_s, end = spin_at + s.drill.spin_s;
  EXPECT_DOUBLE_EQ(voice[0].time_s, s.drill.prepare_s);
  EXPECT_DOUBLE_EQ(voice[1].time_s, spin_at);
  EXPECT_GT(voice[2].time_s, end - 0.2);
  EXPECT_LT(voice[2].time_s, end);
  EXPECT_EQ(room.truth(voice[2].time_s).drill_phase, "spin");  // still in the divot
  for (std::size_t i = 0; i < voice.size(); ++i) {
    EXPECT_DOUBLE_EQ(source.frameTime("voice", i), voice[i].time_s);
    const sensors::EventRecord e = room.renderVoice(i);
    EXPECT_EQ(e.header.device_time_ns, static_cast<std::int64_t>(voice[i].time_s * 1e9));
    EXPECT_NE(e.json.find("\"" + voice[i].command + "\""), std::string::npos) << e.json;
  }
  for (std::size_t i = 3; i < voice.size(); ++i) EXPECT_EQ(room.truth(voice[i].time_s).drill_phase, "touch");
  EXPECT_THROW(room.renderVoice(voice.size()), InvalidInput);
  // Without a pivot and a spin the drill is not calibrated in the session: touches only, or no voice at all.
  Scenario plain = s;
  plain.drill.spin_s = 0;
  said.clear();
  for (const auto& v : OperatingRoom(plain).voiceCommands()) said.push_back(v.command);
  EXPECT_EQ(said, (std::vector<std::string>(4, "touch")));
}

}  // namespace
}  // namespace hipnav::sim
