// AprilTag detection against the library's reference detections on real photographs, and marker poses against
// the simulator's ground truth.
#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <regex>

#include "base/error.h"
#include "sim/operating_room.h"
#include "support/temp_dir.h"
#include "tracking/fiducial/apriltag_detector.h"
#include "tracking/fiducial/marker_pose.h"

namespace hipnav::tracking::fiducial {
namespace {

using hipnav::testing::sourceDir;

sensors::ImageU8 loadGrey(const std::filesystem::path& file) {
  const cv::Mat grey = cv::imread(file.string(), cv::IMREAD_GRAYSCALE);
  EXPECT_FALSE(grey.empty()) << file;
  sensors::ImageU8 image(grey.cols, grey.rows);
  for (int r = 0; r < grey.rows; ++r) std::copy_n(grey.ptr<std::uint8_t>(r), grey.cols, &image.at(r, 0));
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

TEST(AprilTagDetector, MatchesTheLibrarysReferenceDetectionsOnRealPhotos) {
  AprilTagDetectorOptions options;
  options.quad_decimate = 1;  // the reference's settings (test/test_detection.c)
  options.refine_edges = false;
  AprilTagDetector detector(options);
  for (const char* name : {"33369213973_9d9bb4cc96_c", "34085369442_304b6bafd9_c", "34139872896_defdb2f8d9_c"}) {
    const std::filesystem::path dir = sourceDir() / "tests/data/apriltag/photos";
    const auto detections = detector.detect(loadGrey(dir / (std::string(name) + ".jpg")));
    const auto reference = loadReference(dir / (std::string(name) + ".txt"));
    ASSERT_FALSE(reference.empty()) << name;
    EXPECT_EQ(detections.size(), reference.size()) << name;
    std::vector<bool> matched(reference.size(), false);
    for (const auto& d : detections) {
      EXPECT_EQ(d.id, 0);
      // The reference detection with the same corners (back in the library's convention: +0.5 px).
      int best = -1;
      double best_error = INFINITY;
      for (size_t r = 0; r < reference.size(); ++r) {
        double worst = 0;
        for (size_t c = 0; c < 4; ++c) {
          double nearest = INFINITY;
          for (const auto& ref : reference[r]) nearest = std::min(nearest, (d.corners_px[c] + Eigen::Vector2d(0.5, 0.5) - ref).norm());
          worst = std::max(worst, nearest);
        }
        if (worst < best_error) {
          best_error = worst;
          best = static_cast<int>(r);
        }
      }
      ASSERT_GE(best, 0);
      EXPECT_LT(best_error, 0.1) << name << ": every corner within 0.1 px of the reference";
      EXPECT_FALSE(matched[static_cast<size_t>(best)]) << "two detections on one reference tag";
      matched[static_cast<size_t>(best)] = true;
    }
  }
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

// In the simulated room: marker1 (one 60 mm tag) and the drill's cube (five 30 mm tags) seen by cam_rgb and pv.
TEST(MarkerPose, MarkersInTheSimulatedRoomMatchTheTruth) {
  sim::Scenario s = sim::defaultScenario(sourceDir() / "resources");
  sim::OperatingRoom room(s);
  AprilTagDetector detector;
  const double t = s.drill.start_s + s.drill.approach_s + 1.0;  // the drill held at the entry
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
    ASSERT_EQ(cube.status, MarkerStatus::ok) << (pv ? "pv: " : "cam_rgb: ") << cube.reason;
    const geometry::Rigid3 true_cube = camera_from_world * truth.world_from_cube;
    EXPECT_LT((cube.cam_from_marker.translation() - true_cube.translation()).norm(), 2.0) << pv;
    EXPECT_LT(angleDeg(cube.cam_from_marker, true_cube), 1.5) << pv;
    EXPECT_LT(cube.reprojection_px, 0.5);
    EXPECT_GE(cube.tags.size(), 2u) << "the cube shows at least two faces";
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
