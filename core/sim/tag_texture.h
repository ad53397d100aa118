// AprilTag images from the apriltag library's own renderer (private to core/sim).
#pragma once

#include <string>

#include "sensors/image.h"

namespace hipnav::sim {

struct TagImage {
  sensors::ImageU8 pixels;  // one pixel per cell, black 0 / white 255, the white quiet zone included
  int width_at_border = 0;  // cells across the black border square (the tag's size_mm spans these)
};

// Throws InvalidInput for an unknown family or an id the family does not have.
TagImage aprilTagImage(const std::string& family, int id);

}  // namespace hipnav::sim
