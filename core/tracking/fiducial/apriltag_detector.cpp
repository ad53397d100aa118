// The apriltag library's detector. Its corners are in a pixel convention half a pixel off OpenCV's (its pixel i
// spans [i, i + 1]); we return OpenCV's, which our intrinsics and solvePnP use.
#include "tracking/fiducial/apriltag_detector.h"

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

void AprilTagDetectorOptions::validate() const {
  if (!(quad_decimate >= 1 && quad_decimate <= 8)) throw InvalidInput("AprilTag detector: quad_decimate must be in [1, 8]");
  if (!(quad_sigma >= 0 && quad_sigma <= 10)) throw InvalidInput("AprilTag detector: quad_sigma must be in [0, 10]");
  if (max_hamming < 0 || max_hamming > 2) throw InvalidInput("AprilTag detector: max_hamming must be 0, 1 or 2");
  if (threads < 1 || threads > 16) throw InvalidInput("AprilTag detector: threads must be in [1, 16]");
}

struct AprilTagDetector::Impl {
  apriltag_family_t* family = nullptr;
  void (*destroy_family)(apriltag_family_t*) = nullptr;
  apriltag_detector_t* detector = nullptr;
  std::vector<std::uint8_t> grey;
};

AprilTagDetector::AprilTagDetector(AprilTagDetectorOptions options) : impl_(std::make_unique<Impl>()), options_(std::move(options)) {
  options_.validate();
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
  const auto it = families.find(options_.family);
  if (it == families.end()) throw InvalidInput("AprilTag detector: unknown family '" + options_.family + "'");
  impl_->family = it->second.create();
  impl_->destroy_family = it->second.destroy;
  impl_->detector = apriltag_detector_create();
  apriltag_detector_add_family_bits(impl_->detector, impl_->family, options_.max_hamming);
  impl_->detector->quad_decimate = static_cast<float>(options_.quad_decimate);
  impl_->detector->quad_sigma = static_cast<float>(options_.quad_sigma);
  impl_->detector->refine_edges = options_.refine_edges;
  impl_->detector->decode_sharpening = options_.decode_sharpening;
  impl_->detector->nthreads = options_.threads;
}

AprilTagDetector::~AprilTagDetector() {
  apriltag_detector_destroy(impl_->detector);
  impl_->destroy_family(impl_->family);
}

std::vector<TagDetection> AprilTagDetector::detect(const sensors::ImageU8& image) {
  std::vector<TagDetection> out;
  if (image.empty() || image.width < 8 || image.height < 8) return out;
  if (image.channels != 1 && image.channels != 3)
    throw InvalidInput("AprilTag detector: images must be grey or RGB, not " + std::to_string(image.channels) + " channels");
  if (image.data.size() != image.pixelCount() * static_cast<size_t>(image.channels))
    throw InvalidInput("AprilTag detector: the image buffer does not match its size");
  const std::uint8_t* pixels = image.data.data();
  if (image.channels == 3) {
    impl_->grey.resize(image.pixelCount());
    for (size_t i = 0; i < impl_->grey.size(); ++i)
      impl_->grey[i] = static_cast<std::uint8_t>((77 * pixels[3 * i] + 150 * pixels[3 * i + 1] + 29 * pixels[3 * i + 2] + 128) >> 8);
    pixels = impl_->grey.data();
  }
  image_u8_t view{image.width, image.height, image.width, const_cast<std::uint8_t*>(pixels)};
  zarray_t* found = apriltag_detector_detect(impl_->detector, &view);
  for (int i = 0; i < zarray_size(found); ++i) {
    apriltag_detection_t* d;
    zarray_get(found, i, &d);
    TagDetection t;
    t.id = d->id;
    t.hamming = d->hamming;
    t.decision_margin = d->decision_margin;
    for (size_t c = 0; c < 4; ++c) t.corners_px[c] = {d->p[c][0] - 0.5, d->p[c][1] - 0.5};
    t.centre_px = {d->c[0] - 0.5, d->c[1] - 0.5};
    out.push_back(t);
  }
  apriltag_detections_destroy(found);
  return out;
}

}  // namespace hipnav::tracking::fiducial
