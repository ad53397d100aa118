// The pinhole cameras checked against their own geometry: the rasteriser against Embree ray casting, and the
// AprilTag markers in the colour images against the projection of their true corners, found by the apriltag
// library itself.
#include <apriltag.h>
#include <tag36h11.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "base/error.h"
#include "model/primitives.h"
#include "sim/operating_room.h"
#include "sim/rasterizer.h"
#include "sim/raycaster.h"
#include "sim/tag_texture.h"
#include "support/temp_dir.h"

namespace hipnav::sim {
namespace {

using geometry::Rigid3;
using hipnav::testing::sourceDir;

TEST(Rasterizer, DepthEqualsEmbreeRayCastingThroughEachPixelCentre) {
  const model::TriangleMesh femur = model::loadMesh(sourceDir() / "resources/models/femur_right_mm.stl");
  const sensors::PinholeIntrinsics k{640, 480, 570.3, 570.3, 319.5, 239.5, {}};
  const Rigid3 cam_from_femur = Rigid3::translation({5, -10, 650}) * Rigid3::fromAxisAngle(Eigen::Vector3d(1.2, 0.3, 0.1));
  // With back faces culled as the room draws the closed femur (+1: outward winding), and without.
  for (int cull : {0, 1}) {
  SCOPED_TRACE("cull " + std::to_string(cull));
  Rasterizer raster(k);
  raster.clear();
  raster.drawMesh(femur, cam_from_femur, 1, cull);
  Raycaster raycaster;
  raycaster.addMesh(femur, cam_from_femur);
  int both = 0, only_one = 0;
  double worst = 0;
  for (int row = 0; row < k.height; ++row)
    for (int col = 0; col < k.width; ++col) {
      const Eigen::Vector3d dir = Eigen::Vector3d((col - k.cx) / k.fx, (row - k.cy) / k.fy, 1).normalized();
      const RayHit hit = raycaster.cast(Eigen::Vector3d::Zero(), dir, 3000);
      const RasterSample& s = raster.sample(row, col);
      if (hit.hit != (s.object != 0)) {
        ++only_one;  // a ray grazing an edge: float rounding decides
        continue;
      }
      if (!hit.hit) continue;
      ++both;
      worst = std::max(worst, std::abs(hit.distance_mm * dir.z() - 1.0 / s.inv_z));
    }
  EXPECT_GT(both, 5000);
  EXPECT_LT(only_one, both / 500);
  EXPECT_LT(worst, 0.01);  // mm
  }
  // Culling the wrong side leaves only the far surfaces: deeper than Embree's nearest hit.
  Rasterizer inside_out(k);
  inside_out.clear();
  inside_out.drawMesh(femur, cam_from_femur, 1, -1);
  Rasterizer normal(k);
  normal.clear();
  normal.drawMesh(femur, cam_from_femur, 1, 1);
  int deeper = 0;
  for (size_t i = 0; i < normal.samples().size(); ++i)
    deeper += normal.samples()[i].object && inside_out.samples()[i].inv_z < normal.samples()[i].inv_z * 0.999f;
  EXPECT_GT(deeper, 5000);
}

TEST(Rasterizer, TrianglesCrossingTheNearPlaneAreClipped) {
  const sensors::PinholeIntrinsics k{200, 100, 100, 100, 99.5, 49.5, {}};
  Rasterizer raster(k);
  raster.clear();
  // A floor quad 20 mm below the camera from 5 mm (behind the near plane) to 500 mm ahead.
  model::TriangleMesh floor;
  floor.vertices = {{-100, 20, 5}, {100, 20, 5}, {100, 20, 500}, {-100, 20, 500}};
  floor.triangles = {{0, 1, 2}, {0, 2, 3}};
  raster.drawMesh(floor, {}, 1);
  // Row 89 sees the floor at z = 100 * 20 / 39.5 = 50.6 mm, in front of the near plane: drawn.
  ASSERT_EQ(raster.sample(89, 100).object, 1);
  EXPECT_NEAR(1.0 / raster.sample(89, 100).inv_z, 100 * 20 / 39.5, 1e-3);
  EXPECT_EQ(raster.sample(10, 100).object, 0);  // above the horizon: nothing
}

TEST(Rasterizer, TexturesAndPlanesLandWhereTheyProject) {
  const sensors::PinholeIntrinsics k{200, 100, 100, 100, 99.5, 49.5, {}};
  for (double offset : {0.0, -0.3}) {
    Rasterizer raster(k);
    raster.setSampleOffset(offset, -offset);
    // A table 400 mm below a camera looking straight down its +z, then a 2x2 checker quad 300 mm away.
    raster.clearToPlane(Eigen::Vector3d::UnitZ(), 400, 1);
    EXPECT_NEAR(1.0 / raster.sample(raster.height() / 2, raster.width() / 2).inv_z, 400, 1e-3);
    sensors::ImageU8 checker(2, 2);
    checker.at(0, 0) = checker.at(1, 1) = 0;
    checker.at(0, 1) = checker.at(1, 0) = 200;
    raster.drawTexturedQuad({Eigen::Vector3d(-59.25, -30, 300), {60, -30, 300}, {60, 30, 300}, {-59.25, 30, 300}}, checker, 2);
    // Pixel (col, row) = (cx + f x / z, cy + f y / z): the quad spans columns 79.75..119.5, rows 39.5..59.5.
    auto at = [&](int col, int row) { return raster.sample(row, col); };
    EXPECT_EQ(at(85, 45).object, 2);
    EXPECT_EQ(at(85, 45).texel, 0);    // top-left cell
    EXPECT_EQ(at(114, 45).texel, 200);  // top-right
    EXPECT_EQ(at(85, 55).texel, 200);   // bottom-left
    EXPECT_EQ(at(114, 55).texel, 0);
    EXPECT_NEAR(1.0 / at(100, 50).inv_z, 300, 1e-3);
    EXPECT_EQ(at(70, 50).object, 1);  // beside it: the table
    EXPECT_NEAR(1.0 / at(70, 50).inv_z, 400, 1e-3);
    EXPECT_EQ(at(80, 50).object, offset < 0 ? 1 : 2);  // the left edge at column 79.75: the sample at 79.7 misses it
  }
}

TEST(TagTexture, TheLibrarysTagsEqualThePublishedImages) {
  const std::filesystem::path dir = sourceDir() / "tests/data/apriltag/tag36h11";
  for (int id = 0; id < 10; ++id) {
    char name[32];
    std::snprintf(name, sizeof name, "tag36_11_%05d.png", id);
    const cv::Mat reference = cv::imread((dir / name).string(), cv::IMREAD_GRAYSCALE);
    ASSERT_EQ(reference.rows, 10) << name;
    const TagImage tag = aprilTagImage("tag36h11", id);
    EXPECT_EQ(tag.width_at_border, 8);
    ASSERT_EQ(tag.pixels.width, 10);
    ASSERT_EQ(tag.pixels.height, 10);
    for (int row = 0; row < 10; ++row)
      for (int col = 0; col < 10; ++col)
        EXPECT_EQ(tag.pixels.at(row, col), reference.at<std::uint8_t>(row, col)) << name << " " << row << "," << col;
  }
  EXPECT_THROW(aprilTagImage("tag99h1", 0), InvalidInput);
  // The marker files' family table agrees with the library's code counts.
  for (const auto& family : model::aprilTagFamilies()) {
    EXPECT_NO_THROW(aprilTagImage(family.name, family.codes - 1)) << family.name;
    EXPECT_THROW(aprilTagImage(family.name, family.codes), InvalidInput) << family.name;
  }
}

struct Detection {
  int id;
  std::array<Eigen::Vector2d, 4> corners;
};

std::vector<Detection> detectTags(const sensors::ColorFrame& frame) {
  std::vector<std::uint8_t> grey(frame.rgb.pixelCount());
  for (size_t i = 0; i < grey.size(); ++i)
    grey[i] = static_cast<std::uint8_t>((77 * frame.rgb.data[3 * i] + 150 * frame.rgb.data[3 * i + 1] +
                                         29 * frame.rgb.data[3 * i + 2]) >> 8);
  image_u8_t image{frame.rgb.width, frame.rgb.height, frame.rgb.width, grey.data()};
  apriltag_family_t* family = tag36h11_create();
  apriltag_detector_t* detector = apriltag_detector_create();
  apriltag_detector_add_family(detector, family);
  detector->quad_decimate = 1;
  detector->nthreads = 1;
  zarray_t* found = apriltag_detector_detect(detector, &image);
  std::vector<Detection> detections;
  for (int i = 0; i < zarray_size(found); ++i) {
    apriltag_detection_t* d;
    zarray_get(found, i, &d);
    if (d->hamming != 0) continue;
    Detection det{d->id, {}};
    // apriltag's pixel i spans [i, i + 1] (its centre at i + 0.5); our intrinsics follow OpenCV (centre at i).
    for (int c = 0; c < 4; ++c) det.corners[static_cast<size_t>(c)] = {d->p[c][0] - 0.5, d->p[c][1] - 0.5};
    detections.push_back(det);
  }
  apriltag_detections_destroy(found);
  apriltag_detector_destroy(detector);
  tag36h11_destroy(family);
  return detections;
}

// Every tag's black-border corners, as the camera should see them: id -> 4 pixel positions.
std::map<int, std::array<Eigen::Vector2d, 4>> projectedCorners(const OperatingRoom& room, const Truth& truth,
                                                                const Rigid3& world_from_camera,
                                                                const sensors::PinholeIntrinsics& k) {
  std::map<int, std::array<Eigen::Vector2d, 4>> out;
  auto add = [&](const model::MarkerDefinition& marker, const Rigid3& world_from_marker) {
    for (const auto& tag : marker.tags) {
      const double h = tag.size_mm / 2;
      const Eigen::Vector3d corners[4] = {{-h, -h, 0}, {h, -h, 0}, {h, h, 0}, {-h, h, 0}};
      std::array<Eigen::Vector2d, 4> pixels;
      for (size_t i = 0; i < 4; ++i) {
        const Eigen::Vector3d p = world_from_camera.inverse() * (world_from_marker * (tag.marker_from_tag * corners[i]));
        pixels[i] = {k.cx + k.fx * p.x() / p.z(), k.cy + k.fy * p.y() / p.z()};
      }
      out[tag.id] = pixels;
    }
  };
  add(room.scenario().marker1.definition, truth.world_from_marker1);
  add(room.scenario().marker2.definition, truth.world_from_marker2);
  add(room.scenario().drill.cube, truth.world_from_cube);
  return out;
}

// Detected corners against the true ones, in order: the library's p[0..3] are the tag frame's (-h, -h), (h, -h),
// (h, h), (-h, h) (bottom-left, bottom-right, top-right, top-left as the tag is read).
struct CornerErrors {
  std::set<int> ids;
  double worst_px = 0;
  double rms_px = 0;
};

// Tags cut by the image border are found with a guessed corner: they are left out.
CornerErrors compare(const std::vector<Detection>& detections, const std::map<int, std::array<Eigen::Vector2d, 4>>& truth,
                     const sensors::PinholeIntrinsics& k) {
  CornerErrors e;
  double sum_sq = 0;
  int n = 0;
  for (const auto& d : detections) {
    const auto it = truth.find(d.id);
    EXPECT_NE(it, truth.end()) << "tag " << d.id << " is not in the room";
    if (it == truth.end()) continue;
    if (std::any_of(it->second.begin(), it->second.end(), [&](const Eigen::Vector2d& p) {
          return p.x() < 3 || p.y() < 3 || p.x() > k.width - 4 || p.y() > k.height - 4;
        }))
      continue;
    e.ids.insert(d.id);
    for (size_t i = 0; i < 4; ++i) {
      const double error = (d.corners[i] - it->second[i]).norm();
      e.worst_px = std::max(e.worst_px, error);
      sum_sq += error * error;
      ++n;
    }
  }
  e.rms_px = n ? std::sqrt(sum_sq / n) : 0;
  return e;
}

bool seesTheCube(const std::set<int>& ids) {
  return std::any_of(ids.begin(), ids.end(), [](int id) { return id >= 3 && id <= 7; });
}

TEST(ColorCameras, AprilTagCornersAreFoundWhereTheyProject) {
  Scenario s = defaultScenario(sourceDir() / "resources");
  s.headset.glance_marker2_s = 1.0;
  Scenario no_drill = s;
  no_drill.drill.enabled = false;  // at its waiting pose the drill hides a corner of marker2 from the headset
  OperatingRoom room(s), room_without_drill(no_drill);
  struct Case {
    OperatingRoom* room;
    bool pv;
    double t_s;
    std::set<int> must_see;
    bool cube;
  };
  // During the glance the headset sees marker2; then marker1 and the drill's cube, which cam_rgb sees too.
  for (const Case& c : {Case{&room_without_drill, true, 0.5, {2}, false}, Case{&room, true, 9.5, {1}, true},
                        Case{&room, false, 3.0, {1}, true}, Case{&room, false, 9.5, {1}, true}}) {
    const double rate = c.pv ? c.room->pvRateHz() : c.room->colorRateHz();
    const auto sequence = static_cast<std::uint64_t>(c.t_s * rate);
    const sensors::ColorFrame frame = c.pv ? c.room->renderPv(sequence) : c.room->renderColor(sequence);
    const Truth truth = c.room->truth(static_cast<double>(sequence) / rate);
    const auto expected = projectedCorners(*c.room, truth, c.pv ? truth.world_from_pv : truth.world_from_cam_rgb, frame.intrinsics);
    const CornerErrors e = compare(detectTags(frame), expected, frame.intrinsics);
    const std::string where = std::string(c.pv ? "pv" : "cam_rgb") + " at " + std::to_string(c.t_s) + " s";
    for (int id : c.must_see) EXPECT_TRUE(e.ids.count(id)) << where << " misses tag " << id;
    if (c.cube) EXPECT_TRUE(seesTheCube(e.ids)) << where << " misses the cube";
    // With 4 samples per pixel, 0.6 px of blur and 2 grey levels of noise (px).
    EXPECT_LT(e.worst_px, 0.3) << where;
    EXPECT_LT(e.rms_px, 0.15) << where;
  }
}

TEST(ColorCameras, NoiseAndBlurFollowTheSpec) {
  Scenario s = defaultScenario(sourceDir() / "resources");
  s.color_camera.noise = 0;
  OperatingRoom flat(s);
  s.color_camera.noise = 4.0;
  OperatingRoom noisy(s);
  const sensors::ColorFrame a = flat.renderColor(0), b = noisy.renderColor(0);
  ASSERT_EQ(a.rgb.width, 640);
  ASSERT_EQ(a.rgb.channels, 3);
  // Over the bottom-right corner (the drape, away from everything): the difference is the noise alone.
  double sum = 0, sum_sq = 0;
  int n = 0;
  for (int row = 400; row < 470; ++row)
    for (int col = 560; col < 630; ++col)
      for (int ch = 0; ch < 3; ++ch) {
        const double d = double(b.rgb.at(row, col, ch)) - a.rgb.at(row, col, ch);
        sum += d;
        sum_sq += d * d;
        ++n;
      }
  EXPECT_NEAR(sum / n, 0, 0.1);
  EXPECT_NEAR(std::sqrt(sum_sq / n), 4.0, 0.2);
  EXPECT_EQ(a.rgb, flat.renderColor(0).rgb);  // and the same frame again is the same

  // blur_px is the sigma of a Gaussian, in pixels: without noise, blurring the sharp frame gives the blurred one.
  s.color_camera.noise = 0;
  s.color_camera.blur_px = 0;
  OperatingRoom sharp_room(s);
  s.color_camera.blur_px = 1.5;
  OperatingRoom blurred_room(s);
  const sensors::ColorFrame sharp = sharp_room.renderColor(0), blurred = blurred_room.renderColor(0);
  cv::Mat sharp_mat(480, 640, CV_8UC3, const_cast<std::uint8_t*>(sharp.rgb.data.data())), expected;
  cv::GaussianBlur(sharp_mat, expected, cv::Size(0, 0), 1.5);
  const cv::Mat got(480, 640, CV_8UC3, const_cast<std::uint8_t*>(blurred.rgb.data.data()));
  EXPECT_LE(cv::norm(got, expected, cv::NORM_INF), 1.0);
  EXPECT_GT(cv::norm(sharp_mat, expected, cv::NORM_INF), 40.0);  // and the blur is visible at the tags' edges
}

}  // namespace
}  // namespace hipnav::sim
