// The hl2ss "remote Unity scene" (port 3816): the message queue that the Unity plugin's RemoteUnityScene applies
// to its scene (hl2ss 9a70fad2 hl2ss/hl2ss/ipc_mq.cpp, hl2ss_unity/Assets/Scripts/RemoteUnityScene.cs,
// viewer/hl2ss_rus.py). Each command is u32 id, u32 size, `size` bytes; the server answers each with one u32 in
// order: a new object's key, 1 done, 0 refused. The scene is Unity's: left-handed, metres.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <vector>

namespace hipnav::devices::hl2ss {

enum class UnityCommandId : std::uint32_t {
  create_primitive = 0, set_active = 1, set_world_transform = 2, set_local_transform = 3, set_color = 4,
  set_texture = 5, create_text = 6, set_text = 7, say = 8, load_mesh = 15, remove = 16, remove_all = 17,
  begin_display_list = 18, end_display_list = 19, set_target_mode = 20, disconnect = 0xFFFFFFFF,
};
enum class UnityPrimitive : std::uint32_t { sphere = 0, capsule = 1, cylinder = 2, cube = 3, plane = 4, quad = 5 };
const char* unityPrimitiveName(UnityPrimitive primitive);

// Unity's transform: position (m), rotation quaternion x, y, z, w, local scale (a primitive's own size times it:
// sphere and cube 1 m, cylinder and capsule 1 m wide and 2 m long along their local y).
struct UnityTransform {
  std::array<float, 3> position{};
  std::array<float, 4> rotation{0, 0, 0, 1};
  std::array<float, 3> scale{1, 1, 1};
};

// A batch of commands as a client sends it; count() results come back.
class UnityCommandBuffer {
 public:
  void createPrimitive(UnityPrimitive primitive);
  void setActive(std::uint32_t key, bool active);
  void setWorldTransform(std::uint32_t key, const UnityTransform& transform);
  void setColor(std::uint32_t key, const std::array<float, 4>& rgba);
  void createText();
  void setText(std::uint32_t key, float font_size, const std::array<float, 4>& rgba, const std::string& utf8);
  void say(const std::string& utf8);
  void remove(std::uint32_t key);
  void removeAll();
  void beginDisplayList();
  void endDisplayList();
  void setTargetMode(bool use_last);  // false: each command names its key; true: the last created object
  const std::vector<std::uint8_t>& bytes() const { return bytes_; }
  std::size_t count() const { return count_; }

 private:
  void add(UnityCommandId id, const std::vector<std::uint8_t>& data);
  std::vector<std::uint8_t> bytes_;
  std::size_t count_ = 0;
};

struct UnityCommand {
  std::uint32_t id = 0;
  std::vector<std::uint8_t> data;
};
constexpr std::size_t kMaxUnityCommandBytes = 16u << 20;
// How many bytes the first command in `bytes` takes: 0 until its 8-byte head is there. Throws InvalidInput for a
// size over 16 MiB (read before anything is allocated).
std::size_t unityCommandSize(std::span<const std::uint8_t> bytes);
UnityCommand decodeUnityCommand(std::span<const std::uint8_t> bytes);  // exactly one command; throws InvalidInput

// The plugin's scene, for the emulator: what RemoteUnityScene.cs does with each command.
struct UnitySceneObject {
  std::string type;  // a primitive's name, or "text"
  bool active = false;
  UnityTransform transform;
  std::array<float, 4> rgba{1, 1, 1, 1};
  std::string text;
  float font_size = 0;
};
class UnityScene {
 public:
  // The plugin's answer: the new key, 1 done, 0 refused (a short command, an unknown key, a command this plugin
  // version ignores: load_mesh, set_texture's image is kept as "textured" only), ~0 for disconnect.
  std::uint32_t apply(const UnityCommand& command);
  bool inDisplayList() const { return display_list_; }
  const std::map<std::uint32_t, UnitySceneObject>& objects() const { return objects_; }
  const std::vector<std::string>& spoken() const { return spoken_; }
  // One JSON line of the scene (hl2ss-emulate --scene-out): {"t_s", "objects": [{"key", "type", "active",
  // "position", "rotation", "scale", "rgba", "text"}], "spoken": [...]}.
  std::string json(double t_s) const;

 private:
  std::uint32_t keyOf(std::span<const std::uint8_t> data) const;
  std::map<std::uint32_t, UnitySceneObject> objects_;
  std::vector<std::string> spoken_;
  std::uint32_t next_key_ = 1000;
  std::uint32_t last_key_ = 0;
  bool display_list_ = false, use_last_ = false;
};

}  // namespace hipnav::devices::hl2ss
