#include "sim/tag_texture.h"

#include <apriltag.h>
#include <tag16h5.h>
#include <tag25h9.h>
#include <tag36h10.h>
#include <tag36h11.h>
#include <tagCircle21h7.h>
#include <tagCircle49h12.h>
#include <tagCustom48h12.h>
#include <tagStandard41h12.h>
#include <tagStandard52h13.h>

#include <cstdlib>
#include <map>
#include <memory>

#include "base/error.h"

namespace hipnav::sim {

TagImage aprilTagImage(const std::string& family, int id) {
  struct Family {
    apriltag_family_t* (*create)();
    void (*destroy)(apriltag_family_t*);
  };
  static const std::map<std::string, Family> families = {
      {"tag36h11", {tag36h11_create, tag36h11_destroy}},
      {"tag36h10", {tag36h10_create, tag36h10_destroy}},
      {"tag25h9", {tag25h9_create, tag25h9_destroy}},
      {"tag16h5", {tag16h5_create, tag16h5_destroy}},
      {"tagStandard41h12", {tagStandard41h12_create, tagStandard41h12_destroy}},
      {"tagStandard52h13", {tagStandard52h13_create, tagStandard52h13_destroy}},
      {"tagCircle21h7", {tagCircle21h7_create, tagCircle21h7_destroy}},
      {"tagCircle49h12", {tagCircle49h12_create, tagCircle49h12_destroy}},
      {"tagCustom48h12", {tagCustom48h12_create, tagCustom48h12_destroy}}};
  const auto it = families.find(family);
  if (it == families.end()) throw InvalidInput("unknown AprilTag family '" + family + "'");
  std::unique_ptr<apriltag_family_t, void (*)(apriltag_family_t*)> f(it->second.create(), it->second.destroy);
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
