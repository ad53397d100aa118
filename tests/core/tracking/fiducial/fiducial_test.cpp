// AprilTag detection against the library's reference detections on real photographs, and marker poses against
// the simulator's ground truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <common/image_u8.h>
#include <common/pjpeg.h>
#include <random>
#include <regex>

#include "base/error.h"
#include "geometry/pose_covariance.h"
#include "sim/operating_room.h"
#include "support/temp_dir.h"
#include "tracking/fiducial/apriltag_detector.h"
#include "tracking/fiducial/marker_pose.h"

namespace hipnav::tracking::fiducial {
namespace {

using hipnav::testing::sourceDir;

// Decoded by the library's own baseline JPEG decoder (pjpeg, in libapriltag-utils), as its reference was: other
// decoders' IDCTs differ by a grey level here and there, which moves corners by a tenth of a pixel.
sensors::ImageU8 loadGrey(const std::filesystem::path& file) {
  int error = 0;
  pjpeg_t* jpeg = pjpeg_create_from_file(file.string().c_str(), 0, &error);
  EXPECT_NE(jpeg, nullptr) << file << ": pjpeg error " << error;
  if (!jpeg) return {};
  image_u8_t* grey = pjpeg_to_u8_baseline(jpeg);
  sensors::ImageU8 image(grey->width, grey->height);
  for (int r = 0; r < grey->height; ++r) std::copy_n(grey->buf + r * grey->stride, grey->width, &image.at(r, 0));
  image_u8_destroy(grey);
  pjpeg_destroy(jpeg);
  return image;
}

// `id, (x0 y0), (x1 y1), (x2 y2), (x3 y3)` per line, in the library's pixel convention.
std::vector<std::array<Eigen::Vector2d, 4>> loadReference(const std::filesystem::path& file) {
  std::ifstream in(file);
  std::vector<std::array<Eigen::Vector2d, 4>> out;
  std::string line;
  const std::regex corner(R"(\(([-0-9.]+) ([-0-9.]+)\))");
  while (std::getline(in, line)) {
    std::array<Eigen::Vector2d, 4> corners;
    int i = 0;
    for (auto it = std::sregex_iterator(line.begin(), line.end(), corner); it != std::sregex_iterator() && i < 4; ++it, ++i)
      corners[static_cast<size_t>(i)] = {std::stod((*it)[1]), std::stod((*it)[2])};
    if (i == 4) out.push_back(corners);
  }
  return out;
}

// The reference was made with the 2024 library; Debian 12 ships apriltag 3.3.0. With the same settings 42 of the
// 47 reference tags come out identical (to 1e-3 px) and in the same corner order, 2 differ by 0.11 and 0.14 px, and
// 3 of the 25 in the second photo are not found by the older version (12/12, 22/25, 10/10 detected). Asserted:
// every detection within 0.15 px of its reference, 85 % of each photo's within 0.1 px, none extra.
TEST(AprilTagDetector, MatchesTheLibrarysReferenceDetectionsOnRealPhotos) {
  AprilTagDetectorOptions options;
  options.quad_decimate = 1;  // the reference's settings (test/test_detection.c)
  options.refine_edges = false;
  AprilTagDetector detector(options);
  int identical = 0, total = 0;
  for (const char* name : {"33369213973_9d9bb4cc96_c", "34085369442_304b6bafd9_c", "34139872896_defdb2f8d9_c"}) {
    const std::filesystem::path dir = sourceDir() / "tests/data/apriltag/photos";
    const auto detections = detector.detect(loadGrey(dir / (std::string(name) + ".jpg")));
    const auto reference = loadReference(dir / (std::string(name) + ".txt"));
    ASSERT_FALSE(reference.empty()) << name;
    total += static_cast<int>(reference.size());
    EXPECT_LE(detections.size(), reference.size()) << name << ": no detection the reference lacks";
    int within = 0;
    std::vector<bool> matched(reference.size(), false);
    for (const auto& d : detections) {
      EXPECT_EQ(d.id, 0);
      // The reference tag with the same corners, in the same order (back in the library's convention: +0.5 px).
      int best = -1;
      double best_error = INFINITY;
      for (size_t r = 0; r < reference.size(); ++r) {
        double worst = 0;
        for (size_t c = 0; c < 4; ++c) worst = std::max(worst, (d.corners_px[c] + Eigen::Vector2d(0.5, 0.5) - reference[r][c]).norm());
        if (worst < best_error) {
          best_error = worst;
          best = static_cast<int>(r);
        }
      }
      ASSERT_GE(best, 0);
      EXPECT_LT(best_error, 0.15) << name;
      EXPECT_FALSE(matched[static_cast<size_t>(best)]) << "two detections on one reference tag";
      matched[static_cast<size_t>(best)] = true;
      within += best_error < 0.1;
      identical += best_error < 1e-3;
    }
    EXPECT_GE(within, 0.85 * static_cast<double>(reference.size())) << name;
  }
  EXPECT_GE(identical, 0.85 * total);
}

TEST(AprilTagDetector, RefusesBadImagesAndOptions) {
  AprilTagDetector detector;
  EXPECT_TRUE(detector.detect({}).empty());
  EXPECT_TRUE(detector.detect(sensors::ImageU8(4, 4)).empty());
  EXPECT_THROW(detector.detect(sensors::ImageU8(64, 64, 2)), InvalidInput);
  EXPECT_TRUE(detector.detect(sensors::ImageU8(64, 64, 3, 128)).empty());
  AprilTagDetectorOptions bad;
  bad.family = "tag99h9";
  EXPECT_THROW(AprilTagDetector{bad}, InvalidInput);
  bad = {};
  bad.quad_decimate = 0.5;
  EXPECT_THROW(AprilTagDetector{bad}, InvalidInput);
}

double angleDeg(const geometry::Rigid3& a, const geometry::Rigid3& b) {
  return Eigen::AngleAxisd(a.rotation() * b.rotation().inverse()).angle() * 180 / 3.14159265358979;
}

// In the simulated room: marker1 (a 2 x 2 board of 50 mm tags) and the drill's cube (five 30 mm tags) seen by cam_rgb and pv.
TEST(MarkerPose, MarkersInTheSimulatedRoomMatchTheTruth) {
  sim::Scenario s = sim::defaultScenario(sourceDir() / "resources");
  sim::OperatingRoom room(s);
  AprilTagDetectorOptions full_resolution;
  full_resolution.quad_decimate = 1;  // the cube's oblique faces are small
  AprilTagDetector detector(full_resolution);
  const double t = s.drill.start_s + s.drill.approach_s + 1.0;  // the drill held at the entry
  size_t most_faces = 0;
  for (bool pv : {false, true}) {
    const double rate = pv ? room.pvRateHz() : room.colorRateHz();
    const auto sequence = static_cast<std::uint64_t>(t * rate);
    const sensors::ColorFrame frame = pv ? room.renderPv(sequence) : room.renderColor(sequence);
    const sim::Truth truth = room.truth(static_cast<double>(sequence) / rate);
    const geometry::Rigid3 camera_from_world = (pv ? truth.world_from_pv : truth.world_from_cam_rgb).inverse();
    const auto detections = detector.detect(frame.rgb);
    const MarkerPose m1 = estimateMarkerPose(detections, s.marker1.definition, frame.intrinsics);
    ASSERT_EQ(m1.status, MarkerStatus::ok) << (pv ? "pv: " : "cam_rgb: ") << m1.reason;
    const geometry::Rigid3 true_m1 = camera_from_world * truth.world_from_marker1;
    EXPECT_LT((m1.cam_from_marker.translation() - true_m1.translation()).norm(), 2.0) << pv;
    EXPECT_LT(angleDeg(m1.cam_from_marker, true_m1), 1.0) << pv;
    const MarkerPose cube = estimateMarkerPose(detections, s.drill.cube, frame.intrinsics);
    // The cube is mounted corner-on to the headset; the robot's camera may see a single face, whose pose is
    // ambiguous (both solutions are then reported).
    if (!pv && cube.status == MarkerStatus::ambiguous) {
      ASSERT_TRUE(cube.alternative);
      const geometry::Rigid3 true_cube = camera_from_world * truth.world_from_cube;
      EXPECT_LT(std::min(angleDeg(cube.cam_from_marker, true_cube), angleDeg(*cube.alternative, true_cube)), 1.5);
      continue;
    }
    ASSERT_EQ(cube.status, MarkerStatus::ok) << (pv ? "pv: " : "cam_rgb: ") << cube.reason;
    const geometry::Rigid3 true_cube = camera_from_world * truth.world_from_cube;
    EXPECT_LT((cube.cam_from_marker.translation() - true_cube.translation()).norm(), 2.0) << pv;
    EXPECT_LT(angleDeg(cube.cam_from_marker, true_cube), 1.5) << pv;
    EXPECT_LT(cube.reprojection_px, 0.5);
    most_faces = std::max(most_faces, cube.tags.size());
  }
  EXPECT_GE(most_faces, 1u);
}

// The marker's tags that face the camera by more than `min_facing` (the cosine of the view's angle to the face),
// their corners projected through the pinhole k with Gaussian noise.
std::vector<TagDetection> projectTags(const model::MarkerDefinition& marker, const geometry::Rigid3& cam_from_marker,
                                      const sensors::PinholeIntrinsics& k, std::normal_distribution<double>& noise, std::mt19937_64& rng,
                                      double min_facing) {
  std::vector<TagDetection> detections;
  for (const auto& tag : marker.tags) {
    const geometry::Rigid3 cam_from_tag = cam_from_marker * tag.marker_from_tag;
    if (cam_from_tag.rotate(Eigen::Vector3d::UnitZ()).dot(cam_from_tag.translation()) > -min_facing * cam_from_tag.translation().norm()) continue;
    TagDetection d;
    d.id = tag.id;
    const double h = tag.size_mm / 2;
    const Eigen::Vector3d corners[4] = {{-h, -h, 0}, {h, -h, 0}, {h, h, 0}, {-h, h, 0}};
    for (size_t c = 0; c < 4; ++c) {
      const Eigen::Vector3d p = cam_from_tag * corners[c];
      d.corners_px[c] = {k.cx + k.fx * p.x() / p.z() + noise(rng), k.cy + k.fy * p.y() / p.z() + noise(rng)};
    }
    detections.push_back(d);
  }
  return detections;
}

// The cube seen corner-on (three faces) with 0.2 px of corner noise: over many trials the fused fit is more
// accurate than the single tag the fit starts from.
TEST(MarkerPose, ACubesFacesAreFusedIntoOnePose) {
  const model::MarkerDefinition cube = model::loadMarker(sourceDir() / "resources/tools/drill_cube.json");
  const sensors::PinholeIntrinsics k{640, 480, 525, 525, 319.5, 239.5, {}};
  const geometry::Rigid3 cam_from_cube = geometry::Rigid3::translation({10, -5, 450}) *
                                         geometry::Rigid3::fromAxisAngle(Eigen::Vector3d(2.2, 0.6, 0.5));
  std::mt19937_64 rng(2);
  std::normal_distribution<double> noise(0, 0.2);
  double fused_deg = 0, single_deg = 0, fused_mm = 0;
  const int trials = 100;
  for (int trial = 0; trial < trials; ++trial) {
    const std::vector<TagDetection> detections = projectTags(cube, cam_from_cube, k, noise, rng, 0);
    ASSERT_EQ(detections.size(), 3u) << "three faces towards the camera";
    const MarkerPose fused = estimateMarkerPose(detections, cube, k);
    ASSERT_EQ(fused.status, MarkerStatus::ok) << fused.reason;
    ASSERT_EQ(fused.tags.size(), 3u);
    EXPECT_LT(fused.reprojection_px, 0.5);
    fused_deg += angleDeg(fused.cam_from_marker, cam_from_cube) / trials;
    fused_mm += (fused.cam_from_marker.translation() - cam_from_cube.translation()).norm() / trials;
    // The single tag with the smallest reprojection error, as estimateMarkerPose would start from.
    double best_error = INFINITY, best_deg = 0;
    for (const auto& d : detections) {
      const TagPose tag = estimateTagPose(d, 30, k);
      if (tag.reprojection_px < best_error) {
        best_error = tag.reprojection_px;
        best_deg = angleDeg(tag.cam_from_tag * cube.findTag(d.id)->marker_from_tag.inverse(), cam_from_cube);
      }
    }
    single_deg += best_deg / trials;
  }
  EXPECT_LT(fused_mm, 1.0);  // depth along the view is the weak direction of a 40 mm cube at 450 mm
  EXPECT_LT(fused_deg, 0.4);
  EXPECT_LT(fused_deg, single_deg);
  RecordProperty("fused_deg", std::to_string(fused_deg));
  RecordProperty("single_deg", std::to_string(single_deg));
}

// The cube's corners projected from a known pose with Gaussian noise: the pose's predicted error (99 % bound at the
// drill tip, 150 mm below the cube, and at its origin) covers the true error in 99 % of the trials, at the floor's
// noise and at twice it (the residuals then raise the estimate), and is not uselessly loose.
TEST(MarkerPose, ThePredictedErrorCoversTheTrueOne) {
  const model::MarkerDefinition cube = model::loadMarker(sourceDir() / "resources/tools/drill_cube.json");
  const sensors::PinholeIntrinsics k{640, 480, 525, 525, 319.5, 239.5, {}};
  const Eigen::Vector3d tip(0, 0, -150);
  std::mt19937_64 rng(4);
  for (const double sigma_px : {0.2, 0.4}) {
    std::normal_distribution<double> noise(0, sigma_px);
    int trials = 0, covered_origin = 0, covered_tip = 0;
    std::vector<double> looseness;
    for (int trial = 0; trial < 600; ++trial) {
      const geometry::Rigid3 cam_from_cube = geometry::Rigid3::translation({10.0 * (trial % 7) - 30, -5, 400 + (trial % 5) * 30}) *
                                             geometry::Rigid3::fromAxisAngle(Eigen::Vector3d(2.2, 0.6, 0.5 + 0.3 * (trial % 3)));
      const std::vector<TagDetection> detections = projectTags(cube, cam_from_cube, k, noise, rng, 0.2);
      const MarkerPose pose = estimateMarkerPose(detections, cube, k);
      if (pose.status != MarkerStatus::ok) continue;
      ++trials;
      const double origin_error = (pose.cam_from_marker.translation() - cam_from_cube.translation()).norm();
      const double origin_bound = geometry::predictedErrorMm(pose.covariance, pose.cam_from_marker, Eigen::Vector3d::Zero());
      covered_origin += origin_error <= origin_bound;
      covered_tip += (pose.cam_from_marker * tip - cam_from_cube * tip).norm() <= geometry::predictedErrorMm(pose.covariance, pose.cam_from_marker, tip);
      looseness.push_back(origin_bound / std::max(origin_error, 1e-3));
    }
    ASSERT_GT(trials, 300) << sigma_px;
    EXPECT_GE(covered_origin, 0.99 * trials) << sigma_px << " px";
    EXPECT_GE(covered_tip, 0.99 * trials) << sigma_px << " px";
    std::sort(looseness.begin(), looseness.end());
    EXPECT_LT(looseness[looseness.size() / 2], 6.0) << sigma_px << " px: the bound over the true error, median";
    RecordProperty("looseness_" + std::to_string(sigma_px), std::to_string(looseness[looseness.size() / 2]));
  }
}

TEST(MarkerPose, NotSeenAndBadInputSayWhy) {
  const model::MarkerDefinition cube = model::loadMarker(sourceDir() / "resources/tools/drill_cube.json");
  const sensors::PinholeIntrinsics k{640, 480, 525, 525, 319.5, 239.5, {}};
  EXPECT_EQ(estimateMarkerPose({}, cube, k).status, MarkerStatus::not_seen);
  TagDetection other;
  other.id = 99;
  EXPECT_EQ(estimateMarkerPose({other}, cube, k).reason, "none of its tags is in view");
  sensors::PinholeIntrinsics bad = k;
  bad.fx = 0;
  TagDetection tag;
  tag.id = 3;
  tag.corners_px = {Eigen::Vector2d(300, 260), {340, 260}, {340, 220}, {300, 220}};
  EXPECT_THROW(estimateMarkerPose({tag}, cube, bad), InvalidInput);
  // A face-on square is the ambiguous case of a single tag... or not: report it either way without a crash.
  const MarkerPose one = estimateMarkerPose({tag}, cube, k);
  EXPECT_TRUE(one.status == MarkerStatus::ok || one.status == MarkerStatus::ambiguous) << one.reason;
  // Corners that no square makes: a bad fit.
  TagDetection warped = tag;
  warped.corners_px[2] = {400, 150};
  TagDetection second = warped;
  second.id = 4;
  const MarkerPose twisted = estimateMarkerPose({warped, second}, cube, k);
  EXPECT_EQ(twisted.status, MarkerStatus::bad_fit) << twisted.reason;
}

}  // namespace
}  // namespace hipnav::tracking::fiducial
