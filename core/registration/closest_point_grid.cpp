#include "registration/closest_point_grid.h"

#include <cmath>
#include <limits>

#include "base/error.h"

namespace hipnav::registration {

ClosestPointGrid::ClosestPointGrid(const std::vector<Eigen::Vector3f>& points, double cell_mm, double band_mm) {
  if (points.empty()) throw InvalidInput("closest-point grid: no model points");
  if (!(cell_mm >= 0.25 && cell_mm <= 10) || !(band_mm >= cell_mm)) throw InvalidInput("closest-point grid: bad cell or band size");
  Eigen::Vector3f lo = points.front(), hi = points.front();
  for (const auto& p : points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const auto band = static_cast<float>(band_mm), cell = static_cast<float>(cell_mm);
  origin_ = lo - Eigen::Vector3f::Constant(band);
  inv_cell_ = 1.0f / cell;
  const Eigen::Vector3f extent = (hi - lo + Eigen::Vector3f::Constant(2 * band)) * inv_cell_;
  nx_ = static_cast<int>(std::ceil(extent.x())) + 1;
  ny_ = static_cast<int>(std::ceil(extent.y())) + 1;
  nz_ = static_cast<int>(std::ceil(extent.z())) + 1;
  const double count = double(nx_) * ny_ * nz_;
  if (count > 64e6) throw InvalidInput("closest-point grid: " + std::to_string(static_cast<long long>(count)) + " cells; use larger cells or a model region");
  cells_.assign(static_cast<size_t>(count), -1);
  std::vector<float> best(cells_.size(), std::numeric_limits<float>::infinity());
  const int reach = static_cast<int>(std::ceil(band / cell));
  const float band2 = band * band;
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3f g = (points[i] - origin_) * inv_cell_;
    const int cx = static_cast<int>(g.x()), cy = static_cast<int>(g.y()), cz = static_cast<int>(g.z());
    for (int z = std::max(0, cz - reach); z <= std::min(nz_ - 1, cz + reach); ++z)
      for (int y = std::max(0, cy - reach); y <= std::min(ny_ - 1, cy + reach); ++y)
        for (int x = std::max(0, cx - reach); x <= std::min(nx_ - 1, cx + reach); ++x) {
          const Eigen::Vector3f centre = origin_ + cell * Eigen::Vector3f(float(x) + 0.5f, float(y) + 0.5f, float(z) + 0.5f);
          const float d2 = (centre - points[i]).squaredNorm();
          const size_t at = (static_cast<size_t>(z) * ny_ + y) * nx_ + x;
          if (d2 <= band2 && d2 < best[at]) {
            best[at] = d2;
            cells_[at] = static_cast<std::int32_t>(i);
          }
        }
  }
}

}  // namespace hipnav::registration
