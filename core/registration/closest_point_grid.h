// Closest model point by table lookup: a dense voxel grid over the model, each cell within `band_mm` of the
// surface holding the index of the model point closest to the cell's centre. A query is one array read, which is
// what makes the tracking step fast (a k-d tree answers the same question in about a microsecond); the point it
// returns is within half a cell's diagonal of the true closest one, and point-to-plane residuals are insensitive
// to that tangential slack.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace hipnav::registration {

class ClosestPointGrid {
 public:
  ClosestPointGrid() = default;
  // Throws InvalidInput for no points, a cell outside 0.25..10 mm, or a grid beyond 64 M cells.
  ClosestPointGrid(const std::vector<Eigen::Vector3f>& points, double cell_mm, double band_mm);

  // Index of the model point closest to p's cell, or -1 when p is outside the band.
  int lookup(const Eigen::Vector3f& p) const {
    const Eigen::Vector3f g = (p - origin_) * inv_cell_;
    const int x = static_cast<int>(g.x()), y = static_cast<int>(g.y()), z = static_cast<int>(g.z());
    if (g.x() < 0 || g.y() < 0 || g.z() < 0 || x >= nx_ || y >= ny_ || z >= nz_) return -1;
    return cells_[(static_cast<size_t>(z) * ny_ + y) * nx_ + x];
  }
  double cellMm() const { return 1.0 / inv_cell_; }
  std::size_t cellCount() const { return cells_.size(); }

 private:
  Eigen::Vector3f origin_ = Eigen::Vector3f::Zero();
  float inv_cell_ = 1;
  int nx_ = 0, ny_ = 0, nz_ = 0;
  std::vector<std::int32_t> cells_;
};

}  // namespace hipnav::registration
