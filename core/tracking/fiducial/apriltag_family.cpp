#include "tracking/fiducial/apriltag_family.h"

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

#include <map>

#include "base/error.h"

namespace hipnav::tracking::fiducial {

AprilTagFamilyPtr createAprilTagFamily(const std::string& name) {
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
  const auto it = families.find(name);
  if (it == families.end()) throw InvalidInput("unknown AprilTag family '" + name + "'");
  return AprilTagFamilyPtr(it->second.create(), AprilTagFamilyDeleter{it->second.destroy});
}

}  // namespace hipnav::tracking::fiducial
