// Marker definition files.
#include "model/marker.h"

#include <algorithm>

#include "base/error.h"
#include "base/json_reader.h"
#include "base/log.h"
#include "geometry/pose_json.h"

namespace hipnav::model {

const TagPlacement* MarkerDefinition::findTag(int id) const {
  for (const auto& t : tags)
    if (t.id == id) return &t;
  return nullptr;
}

const std::vector<AprilTagFamily>& aprilTagFamilies() {
  // The code counts of apriltag 3.3's families (checked against the library in tests/core/sim).
  static const std::vector<AprilTagFamily> families = {
      {"tag36h11", 587},         {"tag36h10", 2320},        {"tag25h9", 35},
      {"tag16h5", 30},           {"tagStandard41h12", 2115}, {"tagStandard52h13", 48714},
      {"tagCircle21h7", 38},     {"tagCircle49h12", 65535},  {"tagCustom48h12", 42211}};
  return families;
}

MarkerDefinition loadMarker(const std::filesystem::path& file) {
  const std::string name = file.string();
  const nlohmann::json root_value = readJsonFile(file);
  const JsonObjectReader root(root_value, name);
  if (root.integer("version") != 1) root.fail("version", "unsupported marker version (this hipnav reads 1)");
  MarkerDefinition marker;
  marker.name = root.string("name");
  root.string("description", "");
  marker.family = root.string("family", marker.family);
  const auto& families = aprilTagFamilies();
  const auto family = std::find_if(families.begin(), families.end(), [&](const AprilTagFamily& f) { return f.name == marker.family; });
  if (family == families.end()) root.fail("family", "unknown AprilTag family '" + marker.family + "'");
  const nlohmann::json& tags = root.array("tags");
  if (tags.empty() || tags.size() > 64) root.fail("tags", "needs 1 to 64 tags");
  for (size_t i = 0; i < tags.size(); ++i) {
    const JsonObjectReader t(tags[i], name, "tags[" + std::to_string(i) + "]");
    TagPlacement tag;
    tag.id = t.integer("id");
    if (tag.id < 0 || tag.id >= family->codes)
      t.fail("id", marker.family + " has ids 0 to " + std::to_string(family->codes - 1));
    if (marker.findTag(tag.id)) t.fail("id", "tag " + std::to_string(tag.id) + " appears twice");
    tag.size_mm = t.number("size_mm");
    if (!(tag.size_mm > 0) || tag.size_mm > 500) t.fail("size_mm", "must be in (0, 500] mm");
    if (t.has("marker_from_tag"))
      tag.marker_from_tag = geometry::readRowMajorPose(t.array("marker_from_tag"), name, t.fieldPath("marker_from_tag"));
    for (const auto& key : t.unreadKeys()) log::warning(name + ": " + key + ": unknown field (ignored)");
    marker.tags.push_back(tag);
  }
  if (auto body = root.optionalObject("body")) {
    const Eigen::Vector3d size = body->vector3("size_mm");
    if (!(size.minCoeff() > 0) || size.maxCoeff() > 2000) body->fail("size_mm", "each edge must be in (0, 2000] mm");
    marker.body_size_mm = size;
    if (body->has("centre_mm")) marker.body_centre_mm = body->vector3("centre_mm");
    for (const auto& key : body->unreadKeys()) log::warning(name + ": " + key + ": unknown field (ignored)");
  }
  for (const auto& key : root.unreadKeys()) log::warning(name + ": " + key + ": unknown field (ignored)");
  return marker;
}

}  // namespace hipnav::model
