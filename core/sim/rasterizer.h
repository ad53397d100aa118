// A z-buffer triangle rasteriser for the simulator's pinhole cameras (depth camera, colour cameras). It samples
// exactly what a ray cast through one point of each pixel would hit, several times faster than Embree for these
// views (tests/benchmarks/sim_bench.cpp), and gives texture coordinates for the AprilTag markers. Anti-aliasing
// is the caller's: several passes at different sample offsets, averaged.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

#include "geometry/rigid3.h"
#include "model/mesh.h"
#include "sensors/frames.h"

namespace hipnav::sim {

// What covers one sample: the object and its triangle, the depth and, on a textured quad, the texel.
struct RasterSample {
  float inv_z = 0;             // 1 / camera z (mm); 0 = nothing (the far background)
  std::uint32_t triangle = 0;  // index into that object's triangles (planes: 0)
  std::uint16_t object = 0;    // 0 = nothing, else the id passed to draw*
  std::uint8_t texel = 255;    // texture value (untextured: 255)
};

class Rasterizer {
 public:
  // One sample per pixel, at the pixel centre (OpenCV's convention: pixel (col, row) centred at (col, row)).
  // Lens distortion is ignored (the intrinsics' coefficients).
  explicit Rasterizer(const sensors::PinholeIntrinsics& intrinsics);

  const sensors::PinholeIntrinsics& intrinsics() const { return intrinsics_; }
  int width() const { return width_; }
  int height() const { return height_; }
  // Moves every sample to (col + dx, row + dy), |dx|, |dy| < 0.5, for the next draws.
  void setSampleOffset(double dx, double dy);
  const std::vector<RasterSample>& samples() const { return samples_; }
  const RasterSample& sample(int row, int col) const { return samples_[static_cast<size_t>(row) * width_ + col]; }
  // The unit ray through a sample, camera frame.
  Eigen::Vector3d rayDirection(int row, int col) const;

  void clear();
  // Clears, then draws the infinite plane {x : normal . x = offset} (camera frame) where it lies in front of the
  // camera: the table, under everything else.
  void clearToPlane(const Eigen::Vector3d& normal_cam, double offset_mm, std::uint16_t object);
  // A mesh at cam_from_mesh, clipped at kNearMm in front of the camera. cull_winding +1 skips triangles whose counter-clockwise
  // side faces away (the back of a closed, outward-wound mesh: hidden anyway), -1 the opposite, 0 none.
  void drawMesh(const model::TriangleMesh& mesh, const geometry::Rigid3& cam_from_mesh, std::uint16_t object,
                int cull_winding = 0);
  // A planar quad with a grey texture stretched over it: corners (camera frame) at texture (0,0), (1,0), (1,1),
  // (0,1), texture x to the right, y down, nearest-texel lookup (tags are scaled by nearest neighbour).
  void drawTexturedQuad(const std::array<Eigen::Vector3d, 4>& corners_cam, const sensors::ImageU8& texture,
                        std::uint16_t object);

  static constexpr double kNearMm = 10.0;

 private:
  struct Vertex {
    float x, y;   // sample coordinates
    float w;      // 1 / z
    float u, v;   // texture coordinates
  };
  void drawTriangle(const Vertex& a, const Vertex& b, const Vertex& c, std::uint16_t object, std::uint32_t triangle,
                    const sensors::ImageU8* texture);
  // A camera-frame triangle with texture coordinates, clipped at the near plane.
  void drawClipped(const std::array<Eigen::Vector3d, 3>& p, const std::array<Eigen::Vector2d, 3>& uv,
                   std::uint16_t object, std::uint32_t triangle, const sensors::ImageU8* texture);
  Vertex project(const Eigen::Vector3d& p_cam, const Eigen::Vector2d& uv) const;

  sensors::PinholeIntrinsics intrinsics_;
  int width_, height_;
  double fx_, fy_, cx_, cy_;  // the projection onto sample positions
  std::vector<RasterSample> samples_;
  std::vector<Eigen::Vector3d> transformed_;  // scratch
};

}  // namespace hipnav::sim
