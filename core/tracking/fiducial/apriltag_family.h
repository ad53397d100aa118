// The apriltag library's tag families by name, for the detector and the simulator's tag renderer. The library's
// type stays opaque here: include <apriltag.h> where its fields are used.
#pragma once

#include <memory>
#include <string>

struct apriltag_family;

namespace hipnav::tracking::fiducial {

struct AprilTagFamilyDeleter {
  void (*destroy)(apriltag_family*) = nullptr;
  void operator()(apriltag_family* family) const {
    if (destroy) destroy(family);
  }
};
using AprilTagFamilyPtr = std::unique_ptr<apriltag_family, AprilTagFamilyDeleter>;

// Throws InvalidInput for a family the library does not have.
AprilTagFamilyPtr createAprilTagFamily(const std::string& name);

}  // namespace hipnav::tracking::fiducial
