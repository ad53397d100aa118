// Image markers: rigid sets of AprilTags (a single tag like marker1/marker2, or the drill's cube with one tag per
// face), defined in resources/tools/*.json (version 1, docs/marker-format.md).
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "geometry/rigid3.h"

namespace hipnav::model {

// The tag frame: origin at the tag's centre, x to the right and y up as the printed tag is read, z out of the
// printed face. size_mm is the edge of the black border square, whose corners the detector finds.
struct TagPlacement {
  int id = 0;
  double size_mm = 0;
  geometry::Rigid3 marker_from_tag;
};

struct MarkerDefinition {
  std::string name;
  std::string family = "tag36h11";
  std::vector<TagPlacement> tags;
  // The white carrier the tags are printed on (a box, marker frame), for rendering; absent for a bare tag.
  std::optional<Eigen::Vector3d> body_size_mm;
  Eigen::Vector3d body_centre_mm = Eigen::Vector3d::Zero();

  const TagPlacement* findTag(int id) const;
};

// The AprilTag families the apriltag library provides and their number of codes (tag36h11: 587, ...).
struct AprilTagFamily {
  std::string name;
  int codes;
};
const std::vector<AprilTagFamily>& aprilTagFamilies();

// Loads and validates a definition: a known family, 1 to 64 tags with distinct ids the family has, sizes in
// (0, 500] mm. Throws FileError / FormatError naming the field.
MarkerDefinition loadMarker(const std::filesystem::path& file);

}  // namespace hipnav::model
