// Edge-function rasterisation with perspective-correct depth (1/z) and texture coordinates.
#include "sim/rasterizer.h"

#include <algorithm>
#include <cmath>

#include "base/error.h"

namespace hipnav::sim {

Rasterizer::Rasterizer(const sensors::PinholeIntrinsics& intrinsics) : intrinsics_(intrinsics) {
  if (intrinsics.width <= 0 || intrinsics.height <= 0 || !(intrinsics.fx > 0) || !(intrinsics.fy > 0))
    throw InvalidInput("rasterizer: the intrinsics need a positive size and focal length");
  width_ = intrinsics.width;
  height_ = intrinsics.height;
  fx_ = intrinsics.fx;
  fy_ = intrinsics.fy;
  setSampleOffset(0, 0);
  samples_.resize(static_cast<size_t>(width_) * height_);
}

void Rasterizer::setSampleOffset(double dx, double dy) {
  // Sampling at col + dx sees what projects there: the same as sampling pixel centres with cx moved by -dx.
  cx_ = intrinsics_.cx - dx;
  cy_ = intrinsics_.cy - dy;
}

Eigen::Vector3d Rasterizer::rayDirection(int row, int col) const {
  return Eigen::Vector3d((col - cx_) / fx_, (row - cy_) / fy_, 1.0).normalized();
}

void Rasterizer::clear() { std::fill(samples_.begin(), samples_.end(), RasterSample{}); }

void Rasterizer::clearToPlane(const Eigen::Vector3d& n, double offset, std::uint16_t object) {
  // Along the ray z * r (r = [x', y', 1]) the plane is at 1/z = (n . r) / offset: affine in the sample position.
  if (std::abs(offset) < 1e-9) return clear();  // the camera lies in the plane: it sees it edge-on
  const double a = n.x() / (fx_ * offset), b = n.y() / (fy_ * offset);
  const double c = (n.z() - n.x() * cx_ / fx_ - n.y() * cy_ / fy_) / offset;
  for (int row = 0; row < height_; ++row) {
    RasterSample* line = &samples_[static_cast<size_t>(row) * width_];
    const double start = b * row + c;
    for (int col = 0; col < width_; ++col) {
      const float inv_z = static_cast<float>(start + a * col);
      line[col] = inv_z > 0 ? RasterSample{inv_z, 0, object, 255} : RasterSample{};
    }
  }
}

Rasterizer::Vertex Rasterizer::project(const Eigen::Vector3d& p, const Eigen::Vector2d& uv) const {
  const double w = 1.0 / p.z();
  return {static_cast<float>(cx_ + fx_ * p.x() * w), static_cast<float>(cy_ + fy_ * p.y() * w), static_cast<float>(w),
          static_cast<float>(uv.x()), static_cast<float>(uv.y())};
}

void Rasterizer::drawMesh(const model::TriangleMesh& mesh, const geometry::Rigid3& cam_from_mesh, std::uint16_t object,
                          int cull_winding) {
  transformed_.resize(mesh.vertices.size());
  const Eigen::Matrix3d r = cam_from_mesh.rotation().toRotationMatrix();
  const Eigen::Vector3d t = cam_from_mesh.translation();
  for (size_t i = 0; i < mesh.vertices.size(); ++i) transformed_[i] = r * mesh.vertices[i] + t;
  for (size_t i = 0; i < mesh.triangles.size(); ++i) {
    const auto& tri = mesh.triangles[i];
    const Eigen::Vector3d& p0 = transformed_[static_cast<size_t>(tri[0])];
    const Eigen::Vector3d& p1 = transformed_[static_cast<size_t>(tri[1])];
    const Eigen::Vector3d& p2 = transformed_[static_cast<size_t>(tri[2])];
    if (cull_winding != 0 && cull_winding * (p1 - p0).cross(p2 - p0).dot(p0) > 0) continue;  // faces away
    drawClipped({p0, p1, p2}, {Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()}, object,
                static_cast<std::uint32_t>(i), nullptr);
  }
}

void Rasterizer::drawClipped(const std::array<Eigen::Vector3d, 3>& p, const std::array<Eigen::Vector2d, 3>& uv,
                             std::uint16_t object, std::uint32_t triangle, const sensors::ImageU8* texture) {
  if (p[0].z() >= kNearMm && p[1].z() >= kNearMm && p[2].z() >= kNearMm) {
    drawTriangle(project(p[0], uv[0]), project(p[1], uv[1]), project(p[2], uv[2]), object, triangle, texture);
    return;
  }
  // Sutherland-Hodgman against the plane z = near: the part in front is a triangle or a quad.
  std::array<Eigen::Vector3d, 4> q;
  std::array<Eigen::Vector2d, 4> quv;
  int n = 0;
  for (int i = 0; i < 3; ++i) {
    const auto j = static_cast<size_t>((i + 1) % 3), k = static_cast<size_t>(i);
    const bool in_k = p[k].z() >= kNearMm, in_j = p[j].z() >= kNearMm;
    if (in_k) {
      q[static_cast<size_t>(n)] = p[k];
      quv[static_cast<size_t>(n++)] = uv[k];
    }
    if (in_k != in_j) {  // the edge crosses the plane
      const double s = (kNearMm - p[k].z()) / (p[j].z() - p[k].z());
      q[static_cast<size_t>(n)] = p[k] + s * (p[j] - p[k]);
      quv[static_cast<size_t>(n++)] = uv[k] + s * (uv[j] - uv[k]);
    }
  }
  if (n >= 3) drawTriangle(project(q[0], quv[0]), project(q[1], quv[1]), project(q[2], quv[2]), object, triangle, texture);
  if (n == 4) drawTriangle(project(q[0], quv[0]), project(q[2], quv[2]), project(q[3], quv[3]), object, triangle, texture);
}

void Rasterizer::drawTexturedQuad(const std::array<Eigen::Vector3d, 4>& c, const sensors::ImageU8& texture,
                                  std::uint16_t object) {
  const Eigen::Vector2d t0(0, 0), t1(1, 0), t2(1, 1), t3(0, 1);
  drawClipped({c[0], c[1], c[2]}, {t0, t1, t2}, object, 0, &texture);
  drawClipped({c[0], c[2], c[3]}, {t0, t2, t3}, object, 1, &texture);
}

void Rasterizer::drawTriangle(const Vertex& a, const Vertex& b, const Vertex& c, std::uint16_t object,
                              std::uint32_t triangle, const sensors::ImageU8* texture) {
  const double area = double(b.x - a.x) * (c.y - a.y) - double(b.y - a.y) * (c.x - a.x);
  if (!(std::abs(area) > 1e-12)) return;
  const double min_x = std::min({a.x, b.x, c.x}), max_x = std::max({a.x, b.x, c.x});
  const double min_y = std::min({a.y, b.y, c.y}), max_y = std::max({a.y, b.y, c.y});
  // Clamped as doubles before the casts: a triangle far outside the view costs nothing.
  const int x0 = static_cast<int>(std::ceil(std::clamp(min_x, 0.0, double(width_))));
  const int x1 = static_cast<int>(std::floor(std::clamp(max_x, -1.0, double(width_ - 1))));
  const int y0 = static_cast<int>(std::ceil(std::clamp(min_y, 0.0, double(height_))));
  const int y1 = static_cast<int>(std::floor(std::clamp(max_y, -1.0, double(height_ - 1))));
  if (x0 > x1 || y0 > y1) return;
  const double inv_area = 1.0 / area;
  // Barycentric weights are affine in (x, y): l_i = A_i x + B_i y + C_i.
  const double A0 = -(c.y - b.y) * inv_area, B0 = (c.x - b.x) * inv_area;
  const double C0 = (double(c.y - b.y) * b.x - double(c.x - b.x) * b.y) * inv_area;
  const double A1 = -(a.y - c.y) * inv_area, B1 = (a.x - c.x) * inv_area;
  const double C1 = (double(a.y - c.y) * c.x - double(a.x - c.x) * c.y) * inv_area;
  const double A2 = -A0 - A1, B2 = -B0 - B1, C2 = 1.0 - C0 - C1;
  const int tw = texture ? texture->width : 0, th = texture ? texture->height : 0;
  for (int y = y0; y <= y1; ++y) {
    // The span of this row where all three weights are >= 0 (then tested per sample against rounding).
    double lo = x0, hi = x1;
    bool empty = false;
    const double edges[3][2] = {{A0, B0 * y + C0}, {A1, B1 * y + C1}, {A2, B2 * y + C2}};
    for (const auto& [slope, offset] : edges) {
      if (slope > 0) lo = std::max(lo, -offset / slope - 1);
      else if (slope < 0) hi = std::min(hi, -offset / slope + 1);
      else if (offset < 0) empty = true;
    }
    if (empty || lo > hi) continue;
    const int xs = static_cast<int>(std::ceil(lo)), xe = static_cast<int>(std::floor(hi));
    // Weights and 1/z are affine along the row: stepped by their x derivatives.
    double l0 = A0 * xs + B0 * y + C0, l1 = A1 * xs + B1 * y + C1, l2 = A2 * xs + B2 * y + C2;
    double w = l0 * a.w + l1 * b.w + l2 * c.w;
    const double dw = A0 * a.w + A1 * b.w + A2 * c.w;
    RasterSample* line = &samples_[static_cast<size_t>(y) * width_];
    for (int x = xs; x <= xe; ++x, l0 += A0, l1 += A1, l2 += A2, w += dw) {
      if (l0 < 0 || l1 < 0 || l2 < 0) continue;
      RasterSample& s = line[x];
      if (!(w > s.inv_z)) continue;
      std::uint8_t texel = 255;
      if (texture) {
        const double u = (l0 * a.u * a.w + l1 * b.u * b.w + l2 * c.u * c.w) / w;
        const double v = (l0 * a.v * a.w + l1 * b.v * b.w + l2 * c.v * c.w) / w;
        const int tx = std::clamp(static_cast<int>(u * tw), 0, tw - 1), ty = std::clamp(static_cast<int>(v * th), 0, th - 1);
        texel = texture->at(ty, tx);
      }
      s = {static_cast<float>(w), triangle, object, texel};
    }
  }
}

}  // namespace hipnav::sim
