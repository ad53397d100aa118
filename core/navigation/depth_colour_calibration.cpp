// Depth-to-colour calibration from planes: per view, the board's face fitted in the depth image against its plane
// from the colour camera's tag pose; then the rotation from the normals and the translation from the offsets.
#include "navigation/depth_colour_calibration.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <string>

#include "base/error.h"

namespace hipnav::navigation {

using geometry::Rigid3;

namespace {
constexpr double kDeg = 180 / M_PI;

struct Plane {
  Eigen::Vector3d normal;
  double offset = 0;
  double rms_mm = 0;
  int points = 0;
};

// Least-squares plane (the points' centroid and smallest principal axis), refitted once without the points beyond
// 3 RMS; the normal is turned to face the camera at the origin.
Plane fitPlane(std::vector<Eigen::Vector3d> points) {
  Plane plane;
  for (int pass = 0; pass < 2; ++pass) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (const auto& p : points) c += p;
    c /= static_cast<double>(points.size());
    Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
    for (const auto& p : points) scatter += (p - c) * (p - c).transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
    plane.normal = eig.eigenvectors().col(0);
    if (plane.normal.dot(c) > 0) plane.normal = -plane.normal;
    plane.offset = plane.normal.dot(c);
    plane.points = static_cast<int>(points.size());
    plane.rms_mm = std::sqrt(std::max(0.0, eig.eigenvalues()(0)) / static_cast<double>(points.size()));
    if (pass == 0) {
      const double limit = 3 * plane.rms_mm;
      std::erase_if(points, [&](const Eigen::Vector3d& p) { return std::abs(plane.normal.dot(p) - plane.offset) > limit; });
      if (points.size() < 3) break;
    }
  }
  return plane;
}

// The depth pixels of a frame on the board's face: unprojected, taken into the board's frame through the guess, kept
// within the face less the margin and the band about its plane.
void collectFace(const sensors::DepthFrame& frame, const Rigid3& board_from_cam, const Eigen::Vector2d& half_extent,
                 const Eigen::Vector2d& centre, const DepthColourOptions& o, std::vector<Eigen::Vector3d>& out) {
  const sensors::PinholeIntrinsics& k = frame.intrinsics;
  if (frame.depth_mm.width != k.width || frame.depth_mm.height != k.height || !(k.fx > 0) || !(k.fy > 0))
    throw InvalidInput("depth-to-colour calibration: a depth frame's image and intrinsics disagree");
  const Eigen::Matrix3d r = board_from_cam.rotationMatrix();
  const Eigen::Vector3d t = board_from_cam.translation();
  for (int row = 0; row < k.height; ++row)
    for (int col = 0; col < k.width; ++col) {
      const std::uint16_t d = frame.depth_mm.at(row, col);
      if (d == 0) continue;
      const double z = d;
      const Eigen::Vector3d p((col - k.cx) * z / k.fx, (row - k.cy) * z / k.fy, z);
      const Eigen::Vector3d b = r * p + t;
      if (std::abs(b.z()) > o.plane_band_mm || std::abs(b.x() - centre.x()) > half_extent.x() ||
          std::abs(b.y() - centre.y()) > half_extent.y())
        continue;
      out.push_back(p);
    }
}

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

// The views' planes measured: the colour camera's from the tag pose, the depth sensor's from its fit.
std::vector<DepthColourView> measureViews(const std::vector<HandEyeView>& views, const std::vector<sensors::DepthFrame>& depth,
                                          const model::MarkerDefinition& board, const Rigid3& guess, const DepthColourOptions& o,
                                          std::string& rejected) {
  const Eigen::Vector2d half = 0.5 * board.body_size_mm->head<2>() - Eigen::Vector2d::Constant(o.margin_mm);
  const Eigen::Vector2d centre = board.body_centre_mm.head<2>();
  std::vector<DepthColourView> measured;
  for (const HandEyeView& v : views) {
    const Rigid3 board_from_cam = (guess * v.cam_rgb_from_marker).inverse();
    DepthColourView m;
    m.t_s = v.t_s;
    std::vector<Eigen::Vector3d> points;
    for (const sensors::DepthFrame& f : depth) {
      const double t = static_cast<double>(f.header.device_time_ns) * 1e-9;
      if (t < v.t_s || t > v.end_s) continue;
      ++m.depth_frames;
      collectFace(f, board_from_cam, half, centre, o, points);
    }
    if (m.depth_frames == 0) continue;
    if (static_cast<int>(points.size()) < o.min_points * m.depth_frames) {
      rejected += " view at " + std::to_string(v.t_s) + " s: " + std::to_string(points.size()) + " face points;";
      continue;
    }
    const Plane plane = fitPlane(std::move(points));
    if (plane.rms_mm > o.max_plane_rms_mm) {
      rejected += " view at " + std::to_string(v.t_s) + " s: the face is " + std::to_string(plane.rms_mm) + " mm RMS off flat;";
      continue;
    }
    const Eigen::Matrix3d rgb_from_marker = v.cam_rgb_from_marker.rotationMatrix();
    m.normal_rgb = rgb_from_marker.col(2);
    if (m.normal_rgb.dot(v.cam_rgb_from_marker.translation()) > 0) m.normal_rgb = -m.normal_rgb;
    m.offset_rgb_mm = m.normal_rgb.dot(v.cam_rgb_from_marker.translation());
    m.normal_depth = plane.normal;
    m.offset_depth_mm = plane.offset;
    m.points = plane.points;
    m.plane_rms_mm = plane.rms_mm;
    measured.push_back(m);
  }
  return measured;
}

// The rotation taking the colour normals onto the depth ones (Kabsch), and the translation from the offsets:
// n_depth . t = offset_depth - offset_rgb for each view.
void solve(DepthColourResult& r) {
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d normal_scatter = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  for (const DepthColourView& v : r.views) {
    h += v.normal_rgb * v.normal_depth.transpose();
    normal_scatter += v.normal_depth * v.normal_depth.transpose();
    rhs += v.normal_depth * (v.offset_depth_mm - v.offset_rgb_mm);
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1 : 1;
  const Eigen::Matrix3d rotation = svd.matrixV() * d * svd.matrixU().transpose();
  const Eigen::Vector3d translation = normal_scatter.ldlt().solve(rhs);
  r.cam_from_cam_rgb = Rigid3(rotation, translation);
}

// Residuals and the predicted error: the normals' residual angle through (sum of (I - n n^T))^-1 for the rotation,
// the offsets' residual through (sum of n n^T)^-1 for the translation, each axis's worst.
void predict(DepthColourResult& r) {
  const Eigen::Matrix3d rotation = r.cam_from_cam_rgb.rotationMatrix();
  const Eigen::Vector3d t = r.cam_from_cam_rgb.translation();
  const auto n = static_cast<double>(r.views.size());
  double angle2 = 0, offset2 = 0;
  Eigen::Matrix3d rotation_info = Eigen::Matrix3d::Zero(), translation_info = Eigen::Matrix3d::Zero();
  for (const DepthColourView& v : r.views) {
    const Eigen::Vector3d rotated = rotation * v.normal_rgb;
    angle2 += std::pow(std::atan2(rotated.cross(v.normal_depth).norm(), rotated.dot(v.normal_depth)), 2);
    offset2 += std::pow(v.normal_depth.dot(t) - (v.offset_depth_mm - v.offset_rgb_mm), 2);
    rotation_info += -skew(v.normal_depth) * skew(v.normal_depth);  // I - n n^T
    translation_info += v.normal_depth * v.normal_depth.transpose();
  }
  // Two residual components per normal less the rotation's three; one per offset less the translation's three.
  r.normal_rms_deg = std::sqrt(angle2 / std::max(1.0, 2 * n - 3)) * kDeg;
  r.offset_rms_mm = std::sqrt(offset2 / std::max(1.0, n - 3));
  const double sigma_rad = std::max(2 * r.normal_rms_deg, 0.02) / kDeg;  // per normal component
  const double sigma_mm = std::max(2 * r.offset_rms_mm, 0.1);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> rot(rotation_info), tr(translation_info);
  r.predicted = {sigma_mm / std::sqrt(tr.eigenvalues()(0)), sigma_rad / std::sqrt(rot.eigenvalues()(0)) * kDeg};
}

// The normals' spread in the direction they spread least: asin of the root of the smallest eigenvalue of their
// mean outer product (a set tilted one way only has none across it, however far it tilts).
double normalSpreadDeg(const std::vector<DepthColourView>& views) {
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const DepthColourView& v : views) scatter += v.normal_depth * v.normal_depth.transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter / static_cast<double>(views.size()));
  return std::asin(std::sqrt(std::clamp(eig.eigenvalues()(0), 0.0, 1.0))) * kDeg;
}
}  // namespace

void DepthColourOptions::validate() const {
  if (!(margin_mm >= 0 && plane_band_mm > 0 && max_plane_rms_mm > 0 && min_normal_spread_deg >= 0))
    throw InvalidInput("depth-to-colour calibration: the margin, band and limits must be positive");
  if (min_points < 3 || min_views < 3) throw InvalidInput("depth-to-colour calibration: at least 3 points and 3 views");
}

DepthColourResult calibrateDepthToColour(const std::vector<HandEyeView>& views, const std::vector<sensors::DepthFrame>& depth,
                                         const model::MarkerDefinition& board, const Rigid3& guess, const DepthColourOptions& o) {
  o.validate();
  if (!board.body_size_mm) throw InvalidInput("depth-to-colour calibration: the board '" + board.name + "' has no body (no face for the depth sensor)");
  if (depth.empty()) throw InvalidInput("depth-to-colour calibration: no depth frames");
  const Eigen::Vector2d half = 0.5 * board.body_size_mm->head<2>() - Eigen::Vector2d::Constant(o.margin_mm);
  if (!(half.minCoeff() > 10)) throw InvalidInput("depth-to-colour calibration: the board '" + board.name + "' is too small for the margin");
  std::string rejected;
  DepthColourResult r;
  r.views = measureViews(views, depth, board, guess, o, rejected);
  if (static_cast<int>(r.views.size()) < o.min_views)
    throw InvalidInput("depth-to-colour calibration: " + std::to_string(r.views.size()) + " of " + std::to_string(views.size()) +
                       " still views have the board's face in depth, at least " + std::to_string(o.min_views) + " needed" +
                       (rejected.empty() ? std::string(" (no depth frames inside the views)") : ";" + rejected));
  r.normal_spread_deg = normalSpreadDeg(r.views);
  if (r.normal_spread_deg < o.min_normal_spread_deg)
    throw InvalidInput("depth-to-colour calibration: the board's normals spread " + std::to_string(r.normal_spread_deg) +
                       " deg RMS over the views in their least-spread direction, at least " + std::to_string(o.min_normal_spread_deg) +
                       " needed (tilt the camera more, and both ways, between views: neither the rotation about the normals "
                       "nor the translation across them is fixed)");
  solve(r);
  predict(r);
  return r;
}

}  // namespace hipnav::navigation
