#include "sim/tag_texture.h"

#include <apriltag.h>

#include <cstdlib>

#include "base/error.h"
#include "tracking/fiducial/apriltag_family.h"

namespace hipnav::sim {

TagImage aprilTagImage(const std::string& family, int id) {
  const tracking::fiducial::AprilTagFamilyPtr f = tracking::fiducial::createAprilTagFamily(family);
  if (id < 0 || static_cast<std::uint32_t>(id) >= f->ncodes)
    throw InvalidInput(family + " has no tag " + std::to_string(id) + " (ids 0 to " + std::to_string(f->ncodes - 1) + ")");
  image_u8_t* image = apriltag_to_image(f.get(), id);
  TagImage tag;
  tag.width_at_border = f->width_at_border;
  tag.pixels = sensors::ImageU8(image->width, image->height);
  for (int row = 0; row < image->height; ++row)
    for (int col = 0; col < image->width; ++col) tag.pixels.at(row, col) = image->buf[row * image->stride + col];
  // Debian's libapriltag does not export image_u8_destroy; it is these two frees (common/image_u8.c).
  std::free(image->buf);
  std::free(image);
  return tag;
}

}  // namespace hipnav::sim
