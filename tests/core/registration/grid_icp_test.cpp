// The closest-point grid against brute force, the ROI crop, and ICP converging on exact data from a few mm and
// degrees off; bad options refused.
#include <gtest/gtest.h>

#include <random>

#include "base/error.h"
#include "registration/closest_point_grid.h"
#include "registration/roi.h"
#include "registration/surface_icp.h"
#include "registration_fixture.h"

namespace hipnav::registration {
namespace {

using testing::demoFemur;

TEST(ClosestPointGrid, AnswersWithinACellOfTheTrueClosestPoint) {
  const SurfaceModel& s = demoFemur().model->surface();
  std::mt19937 rng(3);
  std::uniform_int_distribution<size_t> pick(0, s.points.size() - 1);
  std::normal_distribution<float> off(0, 2.0f);
  int answered = 0;
  for (int k = 0; k < 2000; ++k) {
    const Eigen::Vector3f q = s.points[pick(rng)] + Eigen::Vector3f(off(rng), off(rng), off(rng));
    float best = INFINITY;
    for (const auto& p : s.points) best = std::min(best, (p - q).norm());
    const int i = s.grid.lookup(q);
    if (best > 5.0f) continue;  // near the band's edge the grid may say -1
    ASSERT_GE(i, 0);
    ++answered;
    // The cell's closest point is at most half a cell diagonal farther than the true one, from q's side.
    EXPECT_LE((s.points[static_cast<size_t>(i)] - q).norm(), best + std::sqrt(3.0f) * 1.0f + 1e-4f);
  }
  EXPECT_GT(answered, 1800);
  EXPECT_EQ(s.grid.lookup(Eigen::Vector3f(1e6f, 0, 0)), -1);
  EXPECT_THROW(ClosestPointGrid({}, 1.0, 4.0), InvalidInput);
  EXPECT_THROW(ClosestPointGrid({Eigen::Vector3f::Zero()}, 0.01, 4.0), InvalidInput);
}

TEST(Roi, CropsToTheSphereAndRefusesBadFrames) {
  sensors::DepthFrame f;
  f.intrinsics = {64, 48, 50, 50, 32, 24, {}};
  f.depth_mm.width = 64;
  f.depth_mm.height = 48;
  f.depth_mm.data.assign(64 * 48, 500);
  const RoiSphere roi{{0, 0, 500}, 40};
  const auto all = cropToRoi(f, roi, 1);
  ASSERT_FALSE(all.empty());
  for (const auto& p : all) EXPECT_LE((p.cast<double>() - roi.centre_mm).norm(), 40 + 1e-3);
  EXPECT_LT(cropToRoi(f, roi, 2).size(), all.size() / 3);
  EXPECT_TRUE(cropToRoi(f, {{0, 0, 2000}, 40}, 1).empty());  // all pixels at 500 mm, the sphere far behind
  EXPECT_TRUE(projectSphere(f.intrinsics, {5000, 0, 500}, 40).empty());
  sensors::DepthFrame bad = f;
  bad.depth_mm.width = 10;
  EXPECT_THROW(cropToRoi(bad, roi, 1), InvalidInput);
  EXPECT_THROW(cropToRoi(f, roi, 0), InvalidInput);
  EXPECT_THROW((RoiSphere{{0, 0, -5}, 40}.validate()), InvalidInput);
  EXPECT_THROW((RoiSphere{{0, 0, 500}, 1}.validate()), InvalidInput);
}

TEST(SurfaceIcp, ConvergesOnExactDataFromAFewMillimetresAndDegreesOff) {
  const SurfaceModel& s = demoFemur().model->surface();
  const geometry::Rigid3 cam_from_femur = geometry::Rigid3::translation({5, -10, 700}) * geometry::Rigid3::fromAxisAngle({0.4, 1.2, -0.3});
  // What a camera at the origin sees of the surface: its camera-facing points.
  std::vector<Eigen::Vector3f> scene;
  for (size_t i = 0; i < s.points.size(); i += 3) {
    const Eigen::Vector3d p = cam_from_femur * s.points[i].cast<double>();
    if (cam_from_femur.rotate(s.normals[i].cast<double>()).dot(p) < 0) scene.push_back(p.cast<float>());
  }
  ASSERT_GT(scene.size(), 500u);
  // 3-4 deg about the femur's origin (some 90 mm from the head) and 5 mm: about 10 mm at the head.
  const geometry::Rigid3 guess = cam_from_femur * geometry::Rigid3::fromAxisAngle({0.03, -0.05, 0.04}, {3, -2, 4});
  const IcpResult r = alignSurface(scene, s, guess);
  EXPECT_EQ(r.termination, IcpTermination::converged) << terminationName(r.termination);
  const geometry::Rigid3 error = cam_from_femur.inverse() * r.cam_from_femur;
  EXPECT_LT(error.translation().norm(), 0.05);
  EXPECT_LT(error.rotationAngle(), 0.05 * 3.14159 / 180);
  EXPECT_GT(r.fitness, 0.99);
  EXPECT_LT(r.rmse_mm, 0.1);
  // Too far off for the grid's band: it says so instead of returning a pose.
  const IcpResult lost = alignSurface(scene, s, geometry::Rigid3::translation({0, 0, 200}) * cam_from_femur);
  EXPECT_EQ(lost.termination, IcpTermination::too_few_correspondences);
  EXPECT_EQ(lost.fitness, 0.0);
  IcpOptions bad;
  bad.max_iterations = 0;
  EXPECT_THROW(alignSurface(scene, s, guess, bad), InvalidInput);
}

}  // namespace
}  // namespace hipnav::registration
