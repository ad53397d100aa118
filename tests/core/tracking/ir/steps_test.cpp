// Each step of the IR pipeline on synthetic input with known answers.
#include <gtest/gtest.h>

#include <random>

#include "base/error.h"
#include "tracking/ir/blobs.h"
#include "tracking/ir/sphere_centres.h"
#include "tracking/ir/ir_evaluation.h"
#include "tracking/ir/target_fit.h"

namespace hipnav::tracking::ir {
namespace {

// A disc of radius r at (col, row), 8x8 supersampled coverage: value = background + coverage * (peak - background).
void drawDisc(sensors::ImageU16& image, double col, double row, double r, double peak, double background) {
  for (int y = static_cast<int>(row - r - 2); y <= static_cast<int>(row + r + 2); ++y)
    for (int x = static_cast<int>(col - r - 2); x <= static_cast<int>(col + r + 2); ++x) {
      if (x < 0 || y < 0 || x >= image.width || y >= image.height) continue;
      int inside = 0;
      for (int a = 0; a < 8; ++a)
        for (int b = 0; b < 8; ++b) {
          const double dx = x + (b + 0.5) / 8 - 0.5 - col, dy = y + (a + 0.5) / 8 - 0.5 - row;
          inside += dx * dx + dy * dy <= r * r;
        }
      const double v = background + inside / 64.0 * (peak - background);
      image.at(y, x) = static_cast<std::uint16_t>(std::max<double>(image.at(y, x), std::round(v)));
    }
}

TEST(Binarize, RunsCoverExactlyThePixelsInRangeInsideTheRegion) {
  sensors::ImageU16 image(100, 40, 1, 10);
  for (int c = 5; c < 9; ++c) image.at(3, c) = 252;
  image.at(3, 60) = 255;
  image.at(3, 61) = 256;  // above the range: not part of the run
  for (int c = 40; c < 100; ++c) image.at(20, c) = 250;  // a long run across the 32-pixel chunks
  image.at(30, 2) = 249;
  std::vector<PixelRun> runs;
  binarize(image, {250, 255}, wholeImage(100, 40), runs);
  ASSERT_EQ(runs.size(), 3u);
  EXPECT_EQ(runs[0].row, 3);
  EXPECT_EQ(runs[0].begin, 5);
  EXPECT_EQ(runs[0].end, 9);
  EXPECT_EQ(runs[1].begin, 60);
  EXPECT_EQ(runs[1].end, 61);
  EXPECT_EQ(runs[2].row, 20);
  EXPECT_EQ(runs[2].begin, 40);
  EXPECT_EQ(runs[2].end, 100);
  // A region that excludes the left part of row 3.
  ValidRegion region = wholeImage(100, 40);
  region.columns[3] = {7, 100};
  binarize(image, {250, 255}, region, runs);
  EXPECT_EQ(runs[0].begin, 7);
  EXPECT_THROW(binarize(image, {250, 255}, wholeImage(99, 40), runs), InvalidInput);
}

TEST(Binarize, EqualsANaivePixelScan) {
  std::mt19937_64 rng(5);
  std::uniform_int_distribution<int> value(0, 300), bright(0, 99);
  for (int trial = 0; trial < 20; ++trial) {
    const int w = 37 + trial * 13, h = 9;
    sensors::ImageU16 image(w, h);
    for (auto& v : image.data) v = static_cast<std::uint16_t>(bright(rng) < 5 ? 250 + value(rng) % 10 : value(rng) % 250);
    ValidRegion region = wholeImage(w, h);
    for (auto& [b, e] : region.columns) {  // rows starting mid-chunk, ending short of a chunk
      b = static_cast<int>(rng() % 7);
      e = w - static_cast<int>(rng() % 5);
    }
    std::vector<PixelRun> runs;
    binarize(image, {250, 255}, region, runs);
    std::vector<std::pair<int, int>> got, expected;
    for (const auto& r : runs)
      for (int c = r.begin; c < r.end; ++c) got.emplace_back(r.row, c);
    for (int r = 0; r < h; ++r)
      for (int c = region.columns[static_cast<size_t>(r)].first; c < region.columns[static_cast<size_t>(r)].second; ++c)
        if (image.at(r, c) >= 250 && image.at(r, c) <= 255) expected.emplace_back(r, c);
    EXPECT_EQ(got, expected) << "trial " << trial;
    for (size_t i = 1; i < runs.size(); ++i)  // maximal runs: never two touching in one row
      if (runs[i].row == runs[i - 1].row) {
        EXPECT_GT(runs[i].begin, runs[i - 1].end);
      }
  }
}

TEST(Binarize, TheValidRegionIsTheMapsCircle) {
  const sensors::UnprojectionMap map =
      sensors::pinholeUnprojectionMap({448, 450, 190, 190, 223.5, 224.5, {}}, 0.48 * 448);
  const ValidRegion region = validRegion(map);
  for (int row = 0; row < 450; row += 7)
    for (int col = 0; col < 448; ++col) EXPECT_EQ(region.contains(row, col), map.isValidPixel(row, col)) << row << "," << col;
}

TEST(FindBlobs, ComponentsAreEightConnectedWithTheirMoments) {
  sensors::ImageU16 image(60, 60, 1, 0);
  // A diagonal line (8-connected: one blob), a 3x3 square, and a single pixel next to the region's edge.
  for (int i = 0; i < 5; ++i) image.at(10 + i, 10 + i) = 255;
  for (int r = 30; r < 33; ++r)
    for (int c = 40; c < 43; ++c) image.at(r, c) = 255;
  image.at(50, 0) = 255;
  std::vector<PixelRun> runs;
  binarize(image, {250, 255}, wholeImage(60, 60), runs);
  std::vector<Blob> blobs;
  findBlobs(runs, wholeImage(60, 60), blobs);
  ASSERT_EQ(blobs.size(), 3u);
  std::sort(blobs.begin(), blobs.end(), [](const Blob& a, const Blob& b) { return a.row < b.row; });
  EXPECT_EQ(blobs[0].area, 5);
  EXPECT_DOUBLE_EQ(blobs[0].row, 12);
  EXPECT_DOUBLE_EQ(blobs[0].col, 12);
  EXPECT_LT(blobs[0].roundness(), 0.1);  // a line
  EXPECT_EQ(blobs[1].area, 9);
  EXPECT_DOUBLE_EQ(blobs[1].row, 31);
  EXPECT_DOUBLE_EQ(blobs[1].col, 41);
  EXPECT_NEAR(blobs[1].mu_cc, 2.0 / 3, 1e-12);
  EXPECT_NEAR(blobs[1].roundness(), 1, 1e-12);
  EXPECT_FALSE(blobs[1].touches_border);
  EXPECT_TRUE(blobs[2].touches_border);  // column 0
  std::vector<RejectedBlob> rejected;
  BlobFilter filter;
  filter.min_area = 2;
  const auto kept = filterBlobs(blobs, filter, &rejected);
  ASSERT_EQ(kept.size(), 1u);
  EXPECT_EQ(kept[0].area, 9);
  ASSERT_EQ(rejected.size(), 2u);
  EXPECT_EQ(rejected[0].reason, "not round");
  EXPECT_EQ(rejected[1].reason, "too small");
}

TEST(FindBlobs, AUShapeJoinsIntoOneBlob) {
  sensors::ImageU16 image(20, 20, 1, 0);
  for (int r = 2; r < 10; ++r) image.at(r, 3) = image.at(r, 9) = 255;  // two arms
  for (int c = 3; c < 10; ++c) image.at(10, c) = 255;                   // joined at the bottom
  std::vector<PixelRun> runs;
  binarize(image, {250, 255}, wholeImage(20, 20), runs);
  std::vector<Blob> blobs;
  findBlobs(runs, wholeImage(20, 20), blobs);
  ASSERT_EQ(blobs.size(), 1u);
  EXPECT_EQ(blobs[0].area, 16 + 7);
}

TEST(WeightedCentre, FindsADiscsCentreToAFewHundredthsOfAPixel) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> frac(0, 1);
  double worst = 0;
  for (int trial = 0; trial < 50; ++trial) {
    sensors::ImageU16 image(40, 40, 1, 100);
    const double col = 20 + frac(rng), row = 18 + frac(rng), r = 1.5 + frac(rng);
    drawDisc(image, col, row, r, 252, 100);
    std::vector<PixelRun> runs;
    binarize(image, {250, 255}, wholeImage(40, 40), runs);
    std::vector<Blob> blobs;
    findBlobs(runs, wholeImage(40, 40), blobs);
    ASSERT_EQ(blobs.size(), 1u);
    const Eigen::Vector2d c = weightedCentre(image, blobs[0]);
    worst = std::max(worst, (c - Eigen::Vector2d(col, row)).norm());
  }
  EXPECT_LT(worst, 0.05);
}

// A ToF frame of one sphere in front of a wall, rendered exactly (pinhole map, no noise).
sensors::TofFrame sphereFrame(const Eigen::Vector3d& centre, double radius, double wall_z) {
  sensors::TofFrame frame;
  frame.sensor = sensors::hololens1ShortThrow();
  const sensors::PinholeIntrinsics k{448, 450, 190, 190, 223.5, 224.5, {}};
  frame.unprojection = std::make_shared<sensors::UnprojectionMap>(sensors::pinholeUnprojectionMap(k, 215));
  frame.reflectivity = sensors::ImageU16(448, 450, 1, 60);
  frame.depth_mm = sensors::ImageU16(448, 450, 1, static_cast<std::uint16_t>(wall_z));
  for (int row = 0; row < 450; ++row)
    for (int col = 0; col < 448; ++col) {
      const Eigen::Vector3d d = Eigen::Vector3d((col - k.cx) / k.fx, (row - k.cy) / k.fy, 1).normalized();
      const double b = -centre.dot(d), c = centre.squaredNorm() - radius * radius, disc = b * b - c;
      if (disc < 0) continue;
      const double t = -b - std::sqrt(disc);
      frame.reflectivity.at(row, col) = 253;
      frame.depth_mm.at(row, col) = static_cast<std::uint16_t>(std::lround(t * d.z()));
    }
  return frame;
}

TEST(SphereCentre, TheRadiusIsAddedAlongTheRay) {
  for (const Eigen::Vector3d& centre : {Eigen::Vector3d(0, 0, 600), Eigen::Vector3d(80, -50, 550), Eigen::Vector3d(-20, 30, 300)}) {
    const sensors::TofFrame frame = sphereFrame(centre, 5.75, 700);
    std::vector<PixelRun> runs;
    const ValidRegion region = validRegion(*frame.unprojection);
    binarize(frame.reflectivity, {250, 255}, region, runs);
    std::vector<Blob> blobs;
    findBlobs(runs, region, blobs);
    ASSERT_EQ(blobs.size(), 1u);
    const SphereCentre c = sphereCentreFromDepth(frame, blobs[0], weightedCentre(frame.reflectivity, blobs[0]), 5.75, 250);
    ASSERT_TRUE(c.ok) << c.reason;
    // Depth is whole millimetres here: the centre is good to about half of one.
    EXPECT_LT((c.centre_mm - centre).norm(), 0.6) << centre.transpose();
    const SphereCentre seed = seedSphereCentre(frame, blobs[0]);
    ASSERT_TRUE(seed.ok);
    EXPECT_GT((seed.centre_mm - centre).norm(), 3.0);  // the seed measured the surface, not the centre
  }
  // No valid depth at all: a reason, no centre.
  sensors::TofFrame frame = sphereFrame({0, 0, 600}, 5.75, 700);
  for (auto& z : frame.depth_mm.data) z = 0;
  std::vector<PixelRun> runs;
  binarize(frame.reflectivity, {250, 255}, wholeImage(448, 450), runs);
  std::vector<Blob> blobs;
  findBlobs(runs, wholeImage(448, 450), blobs);
  ASSERT_EQ(blobs.size(), 1u);
  const SphereCentre c = sphereCentreFromDepth(frame, blobs[0], {blobs[0].col, blobs[0].row}, 5.75, 250);
  EXPECT_FALSE(c.ok);
  EXPECT_EQ(c.reason, "no valid depth on the sphere");
}

model::IrTargetDefinition femurTarget() {
  model::IrTargetDefinition t;
  t.name = "femur";
  t.spheres_mm = {{0, 0, 0}, {42, 0, 0}, {-10, 55, 0}, {94, 74, 0}};
  return t;
}

TEST(FitTargets, IdentifiesAmongSpuriousPointsAndWithOneSphereHidden) {
  const model::IrTargetDefinition target = femurTarget();
  const geometry::Rigid3 sensor_from_target = geometry::Rigid3::fromAxisAngle(Eigen::Vector3d(0.3, -0.2, 1.1), {20, -30, 600});
  std::vector<Eigen::Vector3d> points = {{100, 100, 500}, {-80, 20, 650}};  // spurious
  for (const auto& s : target.spheres_mm) points.push_back(sensor_from_target * s);
  points.push_back({5, 5, 700});
  std::swap(points[2], points[5]);  // order does not matter
  auto poses = fitTargets(points, {target}, {});
  ASSERT_EQ(poses.size(), 1u);
  EXPECT_EQ(poses[0].status, TargetStatus::ok) << poses[0].reason;
  EXPECT_EQ(poses[0].spheres_used, 4);
  EXPECT_TRUE(poses[0].sensor_from_target.isApprox(sensor_from_target, 1e-9, 1e-6));
  EXPECT_LT(poses[0].rms_mm, 1e-6);
  for (size_t s = 0; s < 4; ++s)
    EXPECT_LT((points[static_cast<size_t>(poses[0].point_of_sphere[s])] - sensor_from_target * target.spheres_mm[s]).norm(), 1e-9);
  // Hide sphere 2: three remain, the pose is the same.
  std::vector<Eigen::Vector3d> three;
  for (int s : {0, 1, 3}) three.push_back(sensor_from_target * target.spheres_mm[static_cast<size_t>(s)]);
  three.push_back({300, 0, 800});
  // Without an image to explain the hidden sphere, three points may be a wrong triangle: not ok.
  poses = fitTargets(three, {target}, {});
  EXPECT_EQ(poses[0].status, TargetStatus::inconsistent) << poses[0].reason;
  // The image explains it (here: it says so for the hidden sphere where it should be).
  struct Hidden : SphereVisibility {
    Eigen::Vector3d expected;
    Eigen::Vector3d asked = Eigen::Vector3d::Constant(NAN);
    HiddenSphereVerdict explainMissing(const Eigen::Vector3d& centre_mm, double) const override {
      const_cast<Hidden*>(this)->asked = centre_mm;
      return {(centre_mm - expected).norm() < 1e-6, "test"};
    }
  } hidden;
  hidden.expected = sensor_from_target * target.spheres_mm[2];
  poses = fitTargets(SpherePoints{three, {}, &hidden}, {target}, {});
  EXPECT_EQ(poses[0].status, TargetStatus::ok) << poses[0].reason;
  EXPECT_LT((hidden.asked - hidden.expected).norm(), 1e-6);
  EXPECT_EQ(poses[0].spheres_used, 3);
  EXPECT_EQ(poses[0].point_of_sphere[2], -1);
  EXPECT_TRUE(poses[0].sensor_from_target.isApprox(sensor_from_target, 1e-9, 1e-6));
  TargetFitOptions strict;
  strict.allow_one_hidden = false;
  EXPECT_EQ(fitTargets(SpherePoints{three, {}, &hidden}, {target}, strict)[0].status, TargetStatus::lost);
}

TEST(FitTargets, StatusesSayWhy) {
  const model::IrTargetDefinition target = femurTarget();
  EXPECT_EQ(fitTargets(std::vector<Eigen::Vector3d>{}, {target}, {})[0].reason, "0 sphere point(s), at least 3 needed");
  const auto lost = fitTargets({{0, 0, 0}, {10, 0, 0}, {0, 10, 0}}, {target}, {})[0];
  EXPECT_EQ(lost.status, TargetStatus::lost);
  EXPECT_EQ(lost.reason, "no 3 of 3 points have the target's inter-sphere distances");
  // Distances within tolerance but a bad shape: bad_fit.
  std::vector<Eigen::Vector3d> noisy;
  const Eigen::Vector3d offsets[4] = {{1, -1, 0.5}, {-1, 1, -0.5}, {0.5, 1, 1}, {-1, -0.5, -1}};
  for (size_t i = 0; i < 4; ++i) noisy.push_back(target.spheres_mm[i] + offsets[i] + Eigen::Vector3d(0, 0, 500));
  TargetFitOptions tight;
  tight.max_rms_mm = 0.2;
  tight.max_residual_scale = 1.0;  // and beyond what 0.5 mm of noise per point explains
  const auto bad = fitTargets(noisy, {target}, tight)[0];
  EXPECT_EQ(bad.status, TargetStatus::bad_fit);
  EXPECT_NE(bad.reason.find("above 0.2"), std::string::npos);
  // Two copies of the target in view: which one is which is a guess.
  std::vector<Eigen::Vector3d> two;
  for (const auto& s : target.spheres_mm) two.push_back(s + Eigen::Vector3d(0, 0, 500));
  for (const auto& s : target.spheres_mm) two.push_back(s + Eigen::Vector3d(300, 0, 500));
  EXPECT_EQ(fitTargets(two, {target}, {})[0].status, TargetStatus::ambiguous);
  // 200 random points: bounded time, an answer.
  std::vector<Eigen::Vector3d> cloud;
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-200, 200);
  for (int i = 0; i < 200; ++i) cloud.push_back({u(rng), u(rng), 600 + u(rng)});
  const auto crowded = fitTargets(cloud, {target}, {})[0];
  EXPECT_NE(crowded.status, TargetStatus::ok);
  EXPECT_FALSE(crowded.reason.empty());
}

TEST(LinesPose, RecoversAnExactPoseFromTheOppositeSpheres) {
  const model::IrTargetDefinition target = femurTarget();
  const geometry::Rigid3 sensor_from_target = geometry::Rigid3::fromAxisAngle(Eigen::Vector3d(-0.4, 0.2, 0.7), {-15, 40, 550});
  std::vector<Eigen::Vector3d> points;
  for (const auto& s : target.spheres_mm) points.push_back(sensor_from_target * s);
  const TargetPose identified = fitTargets(points, {target}, {})[0];
  const TargetPose lines = linesPose(points, target, identified);
  EXPECT_EQ(lines.status, TargetStatus::ok);
  EXPECT_TRUE(lines.sensor_from_target.isApprox(sensor_from_target, 1e-9, 1e-6));
  TargetPose three = identified;
  three.spheres_used = 3;
  EXPECT_EQ(linesPose(points, target, three).status, TargetStatus::lost);
  // With 0.3 mm of noise on each sphere the origin moves little: the lines are the diagonals, which cross between
  // their spheres (the sides of this quadrilateral meet 300 mm away, where noise would be multiplied).
  const Eigen::Vector3d noise[4] = {{0.3, 0, 0}, {0, -0.3, 0}, {0, 0, 0.3}, {-0.2, 0.2, 0}};
  std::vector<Eigen::Vector3d> noisy = points;
  for (size_t i = 0; i < 4; ++i) noisy[static_cast<size_t>(identified.point_of_sphere[i])] += noise[i];
  const TargetPose jittered = linesPose(noisy, target, identified);
  EXPECT_LT((jittered.sensor_from_target.translation() - sensor_from_target.translation()).norm(), 1.5);
  EXPECT_GT(jittered.rms_mm, 0);  // its own residual over the four spheres
}

TEST(FitTargets, APermutedOrRepeatedSphereIsNotAmbiguous) {
  const model::IrTargetDefinition target = femurTarget();
  std::vector<Eigen::Vector3d> points;
  for (const auto& s : target.spheres_mm) points.push_back(s + Eigen::Vector3d(0, 0, 500));
  points.push_back(points[2] + Eigen::Vector3d(0.8, 0, 0));  // sphere 2 seen twice, 0.8 mm apart
  const TargetPose pose = fitTargets(points, {target}, {})[0];
  EXPECT_EQ(pose.status, TargetStatus::ok) << pose.reason;
}

TEST(Evaluation, DisplacementsPerMoveAndErrorsPerFrame) {
  // Three dwells (moves -1, 0, 1) 2 mm apart along x, the tracker 0.1 mm long on each move, one frame lost.
  std::vector<MeasuredPose> measured;
  std::vector<TruePose> truth;
  std::uint64_t frame = 0;
  for (int move = -1; move <= 1; ++move)
    for (int k = 0; k < 3; ++k, ++frame) {
      const geometry::Rigid3 t = geometry::Rigid3::translation({2.0 * (move + 1), 0, 600});
      truth.push_back({frame, t, move, true});
      measured.push_back({frame, frame != 4, geometry::Rigid3::translation({2.1 * (move + 1), 0, 600})});
    }
  truth.push_back({frame, geometry::Rigid3::translation({5, 0, 600}), 1, false});  // moving: not in a dwell
  measured.push_back({frame, true, geometry::Rigid3::translation({5, 0, 600})});
  const IrEvaluation e = evaluateIrTracking(measured, truth);
  EXPECT_EQ(e.frames, 10);
  EXPECT_EQ(e.tracked, 9);
  ASSERT_EQ(e.displacement_mm.n, 2);
  EXPECT_NEAR(e.displacement_mm.mean, 0.1, 1e-9);
  EXPECT_NEAR(e.translation_mm.max, 0.2, 1e-9);
  EXPECT_NEAR(e.rotation_deg.max, 0, 1e-9);
}

}  // namespace
}  // namespace hipnav::tracking::ir
