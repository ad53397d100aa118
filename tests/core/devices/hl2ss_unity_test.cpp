// The remote Unity scene: the command bytes as hl2ss's Python client writes them (viewer/hl2ss_rus.py, 9a70fad2),
// the plugin's answers (RemoteUnityScene.cs) in the emulator's scene, the frame conversion, and the HologramSink
// keeping the scene in step with the guidance through the emulator (grey when the guidance goes quiet).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <atomic>
#include <cmath>

#include "devices/hl2ss/emulator.h"
#include "devices/hl2ss/hologram_sink.h"
#include "devices/hl2ss/unity_scene.h"

namespace hipnav::devices::hl2ss {
namespace {

std::vector<std::uint8_t> le32(std::initializer_list<std::uint32_t> words) {
  std::vector<std::uint8_t> out;
  for (std::uint32_t w : words)
    for (int k = 0; k < 4; ++k) out.push_back(static_cast<std::uint8_t>(w >> (8 * k)));
  return out;
}

TEST(UnityCommands, BytesAreThoseOfHl2ssRus) {
  UnityCommandBuffer b;
  b.createPrimitive(UnityPrimitive::cylinder);  // add(0, pack('<I', 2))
  b.setActive(7, true);                         // add(1, pack('<II', 7, 1))
  b.removeAll();                                // add(17, b'')
  b.setTargetMode(true);                        // add(20, pack('<I', 1))
  std::vector<std::uint8_t> expected = le32({0, 4, 2, 1, 8, 7, 1, 17, 0, 20, 4, 1});
  EXPECT_EQ(b.bytes(), expected);
  EXPECT_EQ(b.count(), 4u);
  UnityCommandBuffer t;
  t.setWorldTransform(9, {{1, 2, 3}, {0, 0, 0, 1}, {4, 5, 6}});  // '<Iffffffffff': key then 10 floats
  ASSERT_EQ(t.bytes().size(), 8u + 44u);
  EXPECT_EQ(std::vector<std::uint8_t>(t.bytes().begin(), t.bytes().begin() + 12), le32({2, 44, 9}));
  float x = 0;
  std::memcpy(&x, t.bytes().data() + 12, 4);
  EXPECT_EQ(x, 1.0f);
  UnityCommandBuffer s;
  s.setText(3, 0.4f, {1, 1, 1, 1}, "ok");  // '<Ifffff' + utf-8
  EXPECT_EQ(s.bytes().size(), 8u + 24u + 2u);
  EXPECT_EQ(s.bytes().back(), 'k');
}

TEST(UnityCommands, SizesAreCheckedBeforeAnythingIsAllocated) {
  EXPECT_EQ(unityCommandSize(le32({0})), 0u);  // the head not in yet
  EXPECT_EQ(unityCommandSize(le32({0, 4, 2})), 12u);
  EXPECT_THROW(unityCommandSize(le32({0, 0x7FFFFFFF})), InvalidInput);
  EXPECT_THROW(decodeUnityCommand(le32({0, 4})), InvalidInput);
}

UnityCommand only(const UnityCommandBuffer& b) { return decodeUnityCommand(b.bytes()); }

TEST(UnityScene, AnswersAsThePluginDoes) {
  UnityScene scene;
  UnityCommandBuffer create;
  create.createPrimitive(UnityPrimitive::sphere);
  const std::uint32_t key = scene.apply(only(create));
  ASSERT_NE(key, 0u);
  ASSERT_EQ(scene.objects().count(key), 1u);
  EXPECT_EQ(scene.objects().at(key).type, "sphere");
  EXPECT_FALSE(scene.objects().at(key).active);  // created hidden
  UnityCommandBuffer on, unknown, text_on_sphere, mesh, mode, last, remove;
  on.setActive(key, true);
  EXPECT_EQ(scene.apply(only(on)), 1u);
  EXPECT_TRUE(scene.objects().at(key).active);
  unknown.setActive(key + 99, true);
  EXPECT_EQ(scene.apply(only(unknown)), 0u);
  text_on_sphere.setText(key, 1, {1, 1, 1, 1}, "x");
  EXPECT_EQ(scene.apply(only(text_on_sphere)), 0u);
  EXPECT_EQ(scene.apply({static_cast<std::uint32_t>(UnityCommandId::set_color), le32({key})}), 0u);  // short
  EXPECT_EQ(scene.apply({static_cast<std::uint32_t>(UnityCommandId::load_mesh), {1, 2, 3}}), 0u);   // not in this plugin
  mode.setTargetMode(true);
  EXPECT_EQ(scene.apply(only(mode)), 1u);
  last.setColor(0, {0, 1, 0, 1});  // key 0, but the last created object is the target
  EXPECT_EQ(scene.apply(only(last)), 1u);
  EXPECT_EQ(scene.objects().at(key).rgba[1], 1.0f);
  EXPECT_EQ(scene.apply({static_cast<std::uint32_t>(UnityCommandId::disconnect), {}}), ~0u);
  remove.remove(key);
  EXPECT_EQ(scene.apply(only(remove)), 1u);  // target mode reset by the disconnect: the key is the command's
  EXPECT_TRUE(scene.objects().empty());
}

TEST(UnityFrame, ThePluginsWorldIsOursMirroredInZAndInMetres) {
  const geometry::Rigid3 anchor_from_object(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, -0.5, 0.8).normalized())), Eigen::Vector3d(120, -40, 650));
  const UnityTransform u = unityTransformOf(anchor_from_object, {1, 1, 1});
  // A point of the object, ours and Unity's: Unity's coordinates of every point are ours mirrored in z, in metres.
  const Eigen::Quaterniond q(u.rotation[3], u.rotation[0], u.rotation[1], u.rotation[2]);
  const Eigen::Vector3d t(u.position[0], u.position[1], u.position[2]);
  const Eigen::Matrix3d S = Eigen::Vector3d(1, 1, -1).asDiagonal();
  for (const Eigen::Vector3d& p_mm : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(10, 0, 0), Eigen::Vector3d(0, -25, 40)}) {
    const Eigen::Vector3d ours_m = anchor_from_object * p_mm / 1000;
    const Eigen::Vector3d unitys = q * (S * p_mm / 1000) + t;  // the object's local point mirrored too
    EXPECT_LT((unitys - S * ours_m).norm(), 1e-6) << p_mm.transpose();
  }
}

streaming::StreamUpdate greenUpdate(int stage = 6) {
  streaming::StreamUpdate u;
  u.anchor_from_arrow = geometry::Rigid3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(100, 50, 600));
  u.head = u.shaft = streaming::ArrowState::green;
  u.position_error_mm = 1.2;
  u.angle_error_deg = 0.8;
  u.stage = stage;
  u.stage_name = "navigate";
  u.navigating = true;
  return u;
}

constexpr double kWaitS = 10;  // a bound on a hang, never a pace

struct SinkRig {
  std::atomic<std::int64_t> clock_ns{1'000'000'000};
  Emulator emulator{EmulatorOptions{.port_base = 0}};
  std::unique_ptr<HologramSink> sink;
  SinkRig() {
    emulator.addUnityScene();
    emulator.start();
    HologramSinkOptions o;
    o.port = emulator.port(Port::unity_message_queue);
    o.clock_ns = [this] { return clock_ns.load(); };
    sink = std::make_unique<HologramSink>(o);
    sink->start();
    EXPECT_TRUE(emulator.waitForUnityBatches(1, kWaitS)) << sink->status().reason;  // the objects made
  }
  const UnitySceneObject& ofType(const UnityScene& scene, const std::string& type) {
    for (const auto& [key, o] : scene.objects())
      if (o.type == type) return o;
    throw std::runtime_error("no " + type);
  }
};

TEST(HologramSink, TheArrowIsPlacedAndColouredAsTheGuidanceAndGreyWhenItGoesQuiet) {
  SinkRig rig;
  rig.sink->publish(greenUpdate());
  ASSERT_TRUE(rig.emulator.waitForUnityBatches(2, kWaitS));
  UnityScene scene = rig.emulator.unityScene();
  ASSERT_EQ(scene.objects().size(), 3u);
  const UnitySceneObject& head = rig.ofType(scene, "sphere");
  const UnitySceneObject& shaft = rig.ofType(scene, "cylinder");
  EXPECT_TRUE(head.active && shaft.active);
  const std::array<float, 4> green = unityColourOf(streaming::ArrowState::green);
  EXPECT_EQ(head.rgba, green);
  EXPECT_EQ(shaft.rgba, green);
  // The head 4 mm behind the tip along the arrow (+z ours), mirrored: z -0.600 + 0.004.
  EXPECT_NEAR(head.transform.position[0], 0.100, 1e-6);
  EXPECT_NEAR(head.transform.position[1], 0.050, 1e-6);
  EXPECT_NEAR(head.transform.position[2], -0.596, 1e-6);
  EXPECT_NEAR(shaft.transform.scale[1], 0.0325, 1e-6);  // half of the 65 mm shaft (Unity's cylinder is 2 long)
  EXPECT_EQ(rig.ofType(scene, "text").text, "tip 1.2 mm  axis 0.8 deg");
  ASSERT_EQ(scene.spoken().size(), 1u);
  EXPECT_EQ(scene.spoken()[0], "Stage 6: navigate");

  rig.clock_ns += 150'000'000;  // 150 ms: still fresh
  rig.sink->publish(greenUpdate());  // the same stage: not spoken again
  ASSERT_TRUE(rig.emulator.waitForUnityBatches(3, kWaitS));
  rig.clock_ns += 201'000'000;  // 201 ms without guidance: grey
  ASSERT_TRUE(rig.emulator.waitForUnityBatches(4, kWaitS)) << "no grey batch";
  scene = rig.emulator.unityScene();
  const std::array<float, 4> grey = unityColourOf(streaming::ArrowState::not_tracked);
  EXPECT_EQ(rig.ofType(scene, "sphere").rgba, grey);
  EXPECT_EQ(rig.ofType(scene, "cylinder").rgba, grey);
  EXPECT_EQ(rig.ofType(scene, "text").text, "no fresh guidance");
  EXPECT_EQ(scene.spoken().size(), 1u);
  EXPECT_EQ(rig.sink->status().refused, 0u);
}

TEST(HologramSink, AnUpdateWithoutTheArrowsPoseHidesIt) {
  SinkRig rig;
  streaming::StreamUpdate lost = greenUpdate(4);
  lost.anchor_from_arrow.reset();
  lost.head = lost.shaft = streaming::ArrowState::not_tracked;
  lost.position_error_mm.reset();
  lost.angle_error_deg.reset();
  lost.reason = "femur not registered";
  rig.sink->publish(lost);
  ASSERT_TRUE(rig.emulator.waitForUnityBatches(2, kWaitS));
  const UnityScene scene = rig.emulator.unityScene();
  for (const auto& [key, o] : scene.objects()) EXPECT_FALSE(o.active) << o.type;
  EXPECT_EQ(rig.ofType(scene, "text").text, "femur not registered");
}

TEST(HologramSink, AfterTheSceneDropsItReconnectsAndMakesItsObjectsOnce) {
  SinkRig rig;
  rig.sink->publish(greenUpdate());
  ASSERT_TRUE(rig.emulator.waitForUnityBatches(2, kWaitS));
  rig.emulator.disconnectClients(Port::unity_message_queue);  // the headset app restarts
  ASSERT_TRUE(rig.emulator.waitForUnityBatches(3, kWaitS)) << rig.sink->status().reason;  // the objects again
  rig.sink->publish(greenUpdate());
  ASSERT_TRUE(rig.emulator.waitForUnityBatches(4, kWaitS));
  EXPECT_EQ(rig.emulator.unityScene().objects().size(), 3u);  // remove_all first: no copies left behind
  EXPECT_GE(rig.sink->status().connections, 2u);
}

}  // namespace
}  // namespace hipnav::devices::hl2ss
