// The remote Unity scene's commands (layouts: viewer/hl2ss_rus.py; the plugin's answers: RemoteUnityScene.cs,
// hl2ss 9a70fad2).
#include "devices/hl2ss/unity_scene.h"

#include <nlohmann/json.hpp>

#include "base/error.h"
#include "devices/hl2ss/bytes.h"

namespace hipnav::devices::hl2ss {

const char* unityPrimitiveName(UnityPrimitive p) {
  switch (p) {
    case UnityPrimitive::sphere: return "sphere";
    case UnityPrimitive::capsule: return "capsule";
    case UnityPrimitive::cylinder: return "cylinder";
    case UnityPrimitive::cube: return "cube";
    case UnityPrimitive::plane: return "plane";
    case UnityPrimitive::quad: return "quad";
  }
  return "quad";  // the plugin makes a quad of any other number
}

void UnityCommandBuffer::add(UnityCommandId id, const std::vector<std::uint8_t>& data) {
  ByteWriter w;
  w.u32(static_cast<std::uint32_t>(id));
  w.u32(static_cast<std::uint32_t>(data.size()));
  w.bytes(data);
  bytes_.insert(bytes_.end(), w.data().begin(), w.data().end());
  ++count_;
}

namespace {
std::vector<std::uint8_t> keyed(std::uint32_t key) {
  ByteWriter w;
  w.u32(key);
  return std::move(w.data());
}
}  // namespace

void UnityCommandBuffer::createPrimitive(UnityPrimitive p) { add(UnityCommandId::create_primitive, keyed(static_cast<std::uint32_t>(p))); }

void UnityCommandBuffer::setActive(std::uint32_t key, bool active) {
  ByteWriter w;
  w.u32(key);
  w.u32(active ? 1 : 0);
  add(UnityCommandId::set_active, w.data());
}

void UnityCommandBuffer::setWorldTransform(std::uint32_t key, const UnityTransform& t) {
  ByteWriter w;
  w.u32(key);
  for (float v : t.position) w.f32(v);
  for (float v : t.rotation) w.f32(v);
  for (float v : t.scale) w.f32(v);
  add(UnityCommandId::set_world_transform, w.data());
}

void UnityCommandBuffer::setColor(std::uint32_t key, const std::array<float, 4>& rgba) {
  ByteWriter w;
  w.u32(key);
  for (float v : rgba) w.f32(v);
  add(UnityCommandId::set_color, w.data());
}

void UnityCommandBuffer::createText() { add(UnityCommandId::create_text, {}); }

void UnityCommandBuffer::setText(std::uint32_t key, float font_size, const std::array<float, 4>& rgba, const std::string& utf8) {
  ByteWriter w;
  w.u32(key);
  w.f32(font_size);
  for (float v : rgba) w.f32(v);
  w.bytes(std::span(reinterpret_cast<const std::uint8_t*>(utf8.data()), utf8.size()));
  add(UnityCommandId::set_text, w.data());
}

void UnityCommandBuffer::say(const std::string& utf8) {
  add(UnityCommandId::say, std::vector<std::uint8_t>(utf8.begin(), utf8.end()));
}
void UnityCommandBuffer::remove(std::uint32_t key) { add(UnityCommandId::remove, keyed(key)); }
void UnityCommandBuffer::removeAll() { add(UnityCommandId::remove_all, {}); }
void UnityCommandBuffer::beginDisplayList() { add(UnityCommandId::begin_display_list, {}); }
void UnityCommandBuffer::endDisplayList() { add(UnityCommandId::end_display_list, {}); }
void UnityCommandBuffer::setTargetMode(bool use_last) { add(UnityCommandId::set_target_mode, keyed(use_last ? 1 : 0)); }

std::size_t unityCommandSize(std::span<const std::uint8_t> bytes) {
  if (bytes.size() < 8) return 0;
  ByteReader r(bytes, "hl2ss Unity command");
  (void)r.u32("id");
  const std::uint32_t size = r.u32("size");
  if (size > kMaxUnityCommandBytes)
    throw InvalidInput("hl2ss Unity command: size: " + std::to_string(size) + " bytes (at most 16 MiB)");
  return 8 + std::size_t{size};
}

UnityCommand decodeUnityCommand(std::span<const std::uint8_t> bytes) {
  const std::size_t size = unityCommandSize(bytes);
  if (size == 0 || bytes.size() != size)
    throw InvalidInput("hl2ss Unity command: " + std::to_string(bytes.size()) + " bytes, " + std::to_string(size) + " expected");
  ByteReader r(bytes, "hl2ss Unity command");
  UnityCommand c;
  c.id = r.u32("id");
  const auto data = r.bytes(r.u32("size"), "data");
  c.data.assign(data.begin(), data.end());
  return c;
}

namespace {

float f32At(std::span<const std::uint8_t> data, std::size_t offset) {
  return ByteReader(data.subspan(offset, 4), "hl2ss Unity command").f32("value");
}
std::uint32_t u32At(std::span<const std::uint8_t> data, std::size_t offset) {
  return ByteReader(data.subspan(offset, 4), "hl2ss Unity command").u32("value");
}

UnityTransform transformAt(std::span<const std::uint8_t> data) {
  UnityTransform t;
  for (std::size_t i = 0; i < 3; ++i) t.position[i] = f32At(data, 4 + 4 * i);
  for (std::size_t i = 0; i < 4; ++i) t.rotation[i] = f32At(data, 16 + 4 * i);
  for (std::size_t i = 0; i < 3; ++i) t.scale[i] = f32At(data, 32 + 4 * i);
  return t;
}

}  // namespace

std::uint32_t UnityScene::keyOf(std::span<const std::uint8_t> data) const { return use_last_ ? last_key_ : u32At(data, 0); }

std::uint32_t UnityScene::apply(const UnityCommand& c) {
  const std::span<const std::uint8_t> d(c.data);
  // The plugin checks each command's size first and answers 0 to a short one (RemoteUnityScene.cs MSG_*).
  const auto object = [&](std::size_t min_size) -> UnitySceneObject* {
    if (d.size() < min_size) return nullptr;
    const auto it = objects_.find(keyOf(d));
    return it == objects_.end() ? nullptr : &it->second;
  };
  const auto created = [&](std::string type) {
    const std::uint32_t key = next_key_++;
    objects_[key] = {std::move(type)};
    last_key_ = key;
    return key;
  };
  switch (static_cast<UnityCommandId>(c.id)) {
    case UnityCommandId::create_primitive:
      return d.size() < 4 ? 0 : created(unityPrimitiveName(static_cast<UnityPrimitive>(std::min<std::uint32_t>(u32At(d, 0), 5))));
    case UnityCommandId::create_text: return created("text");
    case UnityCommandId::set_active:
      if (UnitySceneObject* o = object(8)) return o->active = u32At(d, 4) != 0, 1;
      return 0;
    case UnityCommandId::set_world_transform:
    case UnityCommandId::set_local_transform:
      if (UnitySceneObject* o = object(44)) return o->transform = transformAt(d), 1;
      return 0;
    case UnityCommandId::set_color:
      if (UnitySceneObject* o = object(20)) return o->rgba = {f32At(d, 4), f32At(d, 8), f32At(d, 12), f32At(d, 16)}, 1;
      return 0;
    case UnityCommandId::set_texture: return object(4) ? 1 : 0;
    case UnityCommandId::set_text:
      if (UnitySceneObject* o = object(24); o && o->type == "text") {
        o->font_size = f32At(d, 4);
        o->rgba = {f32At(d, 8), f32At(d, 12), f32At(d, 16), f32At(d, 20)};
        o->text.assign(d.begin() + 24, d.end());
        return 1;
      }
      return 0;
    case UnityCommandId::say: spoken_.emplace_back(d.begin(), d.end()); return 1;
    case UnityCommandId::remove:
      if (d.size() < 4) return 0;
      return objects_.erase(keyOf(d)) ? 1 : 0;
    case UnityCommandId::remove_all: objects_.clear(); return 1;
    case UnityCommandId::begin_display_list: display_list_ = true; return 1;
    case UnityCommandId::end_display_list: display_list_ = false; return 1;
    case UnityCommandId::set_target_mode:
      if (d.size() < 4) return 0;
      use_last_ = u32At(d, 0) != 0;
      return 1;
    case UnityCommandId::disconnect:
      display_list_ = use_last_ = false;
      last_key_ = 0;
      return ~0u;
    case UnityCommandId::load_mesh: break;  // not in this plugin version's ProcessMessage: 0
  }
  return 0;
}

std::string UnityScene::json(double t_s) const {
  nlohmann::json objects = nlohmann::json::array();
  for (const auto& [key, o] : objects_) {
    nlohmann::json j = {{"key", key}, {"type", o.type}, {"active", o.active}, {"position", o.transform.position},
                        {"rotation", o.transform.rotation}, {"scale", o.transform.scale}, {"rgba", o.rgba}};
    if (o.type == "text") j["text"] = o.text;
    objects.push_back(std::move(j));
  }
  // Text is what a client sent: bytes that are not UTF-8 are replaced, not thrown on.
  return nlohmann::json{{"t_s", t_s}, {"objects", std::move(objects)}, {"spoken", spoken_}}.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace hipnav::devices::hl2ss
