// OpenCV's solvePnP (IPPE for a square, LM refinement for several tags), behind our types.
#include "tracking/fiducial/marker_pose.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include <Eigen/Cholesky>

#include <algorithm>
#include <cmath>
#include <iterator>
#include <utility>

#include "base/error.h"

namespace hipnav::tracking::fiducial {
namespace {

cv::Mat cameraMatrix(const sensors::PinholeIntrinsics& k) {
  if (!(k.fx > 0) || !(k.fy > 0)) throw InvalidInput("marker pose: the intrinsics need a positive focal length");
  return (cv::Mat_<double>(3, 3) << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
}

cv::Mat distortion(const sensors::PinholeIntrinsics& k) {
  return (cv::Mat_<double>(1, 5) << k.distortion[0], k.distortion[1], k.distortion[2], k.distortion[3], k.distortion[4]);
}

geometry::Rigid3 toRigid(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat r;
  cv::Rodrigues(rvec, r);
  Eigen::Matrix3d rotation;
  cv::cv2eigen(r, rotation);
  return geometry::Rigid3(rotation, Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)));
}

void toCv(const geometry::Rigid3& pose, cv::Mat& rvec, cv::Mat& tvec) {
  cv::Mat r;
  cv::eigen2cv(Eigen::Matrix3d(pose.rotation().toRotationMatrix()), r);
  cv::Rodrigues(r, rvec);
  const Eigen::Vector3d t = pose.translation();
  tvec = (cv::Mat_<double>(3, 1) << t.x(), t.y(), t.z());
}

// The tag frame's corners in the detection's order.
std::vector<cv::Point3d> tagCorners(double size_mm, const geometry::Rigid3& marker_from_tag = {}) {
  const double h = size_mm / 2;
  const Eigen::Vector3d corners[4] = {{-h, -h, 0}, {h, -h, 0}, {h, h, 0}, {-h, h, 0}};
  std::vector<cv::Point3d> out;
  for (const auto& c : corners) {
    const Eigen::Vector3d p = marker_from_tag * c;
    out.emplace_back(p.x(), p.y(), p.z());
  }
  return out;
}

double rmsReprojection(const std::vector<cv::Point3d>& object, const std::vector<cv::Point2d>& image, const cv::Mat& rvec,
                       const cv::Mat& tvec, const cv::Mat& k, const cv::Mat& dist) {
  std::vector<cv::Point2d> projected;
  cv::projectPoints(object, rvec, tvec, k, dist, projected);
  double sum = 0;
  for (size_t i = 0; i < image.size(); ++i) {
    const cv::Point2d d = projected[i] - image[i];
    sum += d.dot(d);
  }
  return std::sqrt(sum / static_cast<double>(image.size()));
}

// A variance estimated from few residuals is itself uncertain: to keep a 99 % bound, it is scaled by the ratio of
// the 99 % quantiles of 3 F(3, dof) and chi-square(3) (what a t-test does for one dimension). Tabulated for the
// degrees of freedom of 1-5 tags (2, 10, 18, 26, 34) and beyond; interpolated in 1 / dof.
double residualEstimateInflation(double dof) {
  static const std::pair<double, double> kTable[] = {{2, 26.2}, {10, 1.73}, {18, 1.346}, {26, 1.227}, {34, 1.169}, {60, 1.092}, {1e9, 1.0}};
  if (dof <= kTable[0].first) return kTable[0].second;
  for (size_t i = 1; i < std::size(kTable); ++i)
    if (dof <= kTable[i].first) {
      const double a = 1 / kTable[i - 1].first, b = 1 / kTable[i].first, f = (1 / dof - a) / (b - a);
      return kTable[i - 1].second + f * (kTable[i].second - kTable[i - 1].second);
    }
  return 1.0;
}

// The covariance of cam_from_marker from the corners: (J^T J)^-1 sigma^2, J the projection's derivative with respect
// to the pose's (dw, dv) by central differences, sigma the residuals' estimate (2N - 6 degrees of freedom, inflated
// for its own uncertainty) or the floor.
geometry::PoseCovariance poseCovariance(const std::vector<cv::Point3d>& object, const std::vector<cv::Point2d>& image,
                                        const geometry::Rigid3& cam_from_marker, const cv::Mat& k, const cv::Mat& dist,
                                        double sigma_floor_px) {
  auto project = [&](const geometry::Rigid3& pose) {
    cv::Mat rvec, tvec;
    toCv(pose, rvec, tvec);
    std::vector<cv::Point2d> projected;
    cv::projectPoints(object, rvec, tvec, k, dist, projected);
    return projected;
  };
  const size_t n = object.size();
  Eigen::MatrixXd jacobian(2 * n, 6);
  for (int axis = 0; axis < 6; ++axis) {
    const double h = axis < 3 ? 1e-6 : 1e-4;  // rad, mm
    geometry::PoseError step = geometry::PoseError::Zero();
    step[axis] = h;
    const auto plus = project(geometry::perturbedPose(cam_from_marker, step));
    const auto minus = project(geometry::perturbedPose(cam_from_marker, -step));
    for (size_t i = 0; i < n; ++i) {
      jacobian(2 * i, axis) = (plus[i].x - minus[i].x) / (2 * h);
      jacobian(2 * i + 1, axis) = (plus[i].y - minus[i].y) / (2 * h);
    }
  }
  const auto at = project(cam_from_marker);
  double ssr = 0;
  for (size_t i = 0; i < n; ++i) ssr += (at[i] - image[i]).dot(at[i] - image[i]);
  const double dof = std::max(1.0, 2.0 * double(n) - 6);
  const double sigma2 = std::max(ssr / dof * residualEstimateInflation(dof), sigma_floor_px * sigma_floor_px);
  const Eigen::Matrix<double, 6, 6> normal = jacobian.transpose() * jacobian;
  const Eigen::LDLT<Eigen::Matrix<double, 6, 6>> solver(normal);
  geometry::PoseCovariance c = sigma2 * solver.solve(Eigen::Matrix<double, 6, 6>::Identity());
  if (solver.info() != Eigen::Success || !c.allFinite()) return geometry::PoseCovariance::Identity() * 1e6;  // unconstrained
  return 0.5 * (c + c.transpose());
}

}  // namespace

TagPose estimateTagPose(const TagDetection& detection, double size_mm, const sensors::PinholeIntrinsics& intrinsics) {
  if (!(size_mm > 0)) throw InvalidInput("tag pose: the tag size must be positive");
  const cv::Mat k = cameraMatrix(intrinsics), dist = distortion(intrinsics);
  // SOLVEPNP_IPPE_SQUARE wants the corners in the order (-h, h), (h, h), (h, -h), (-h, -h): ours reversed.
  std::vector<cv::Point3d> object = tagCorners(size_mm);
  std::reverse(object.begin(), object.end());
  std::vector<cv::Point2d> image;
  for (auto it = detection.corners_px.rbegin(); it != detection.corners_px.rend(); ++it) image.emplace_back(it->x(), it->y());
  std::vector<cv::Mat> rvecs, tvecs;
  std::vector<double> errors;
  cv::solvePnPGeneric(object, image, k, dist, rvecs, tvecs, false, cv::SOLVEPNP_IPPE_SQUARE, cv::noArray(), cv::noArray(), errors);
  TagPose pose;
  if (rvecs.empty()) {
    pose.reprojection_px = pose.alternative_reprojection_px = INFINITY;
    return pose;
  }
  // solvePnPGeneric sorts the solutions by reprojection error.
  pose.cam_from_tag = toRigid(rvecs[0], tvecs[0]);
  pose.reprojection_px = errors.empty() ? rmsReprojection(object, image, rvecs[0], tvecs[0], k, dist) : errors[0];
  if (rvecs.size() > 1) {
    pose.alternative = toRigid(rvecs[1], tvecs[1]);
    pose.alternative_reprojection_px = errors.size() > 1 ? errors[1] : rmsReprojection(object, image, rvecs[1], tvecs[1], k, dist);
  } else {
    pose.alternative = pose.cam_from_tag;
    pose.alternative_reprojection_px = INFINITY;
  }
  return pose;
}

const char* markerStatusName(MarkerStatus status) {
  switch (status) {
    case MarkerStatus::ok: return "ok";
    case MarkerStatus::not_seen: return "not_seen";
    case MarkerStatus::ambiguous: return "ambiguous";
    case MarkerStatus::bad_fit: return "bad_fit";
  }
  return "?";
}

void MarkerPoseOptions::validate() const {
  if (!(max_reprojection_px > 0)) throw InvalidInput("marker pose: max_reprojection_px must be positive");
  if (!(corner_sigma_floor_px > 0)) throw InvalidInput("marker pose: corner_sigma_floor_px must be positive");
}

MarkerPose estimateMarkerPose(const std::vector<TagDetection>& detections, const model::MarkerDefinition& marker,
                              const sensors::PinholeIntrinsics& intrinsics, const MarkerPoseOptions& options) {
  options.validate();
  MarkerPose result;
  result.marker = marker.name;
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  // The best single tag gives the starting pose (and the answer, for one tag).
  TagPose best_tag;
  const model::TagPlacement* best_placement = nullptr;
  for (const auto& d : detections) {
    const model::TagPlacement* placement = marker.findTag(d.id);
    if (!placement) continue;
    if (std::find(result.tags.begin(), result.tags.end(), d.id) != result.tags.end()) continue;  // seen twice: keep the first
    result.tags.push_back(d.id);
    for (const auto& p : tagCorners(placement->size_mm, placement->marker_from_tag)) object.push_back(p);
    for (const auto& c : d.corners_px) image.emplace_back(c.x(), c.y());
    const TagPose tag = estimateTagPose(d, placement->size_mm, intrinsics);
    if (!best_placement || tag.reprojection_px < best_tag.reprojection_px) {
      best_tag = tag;
      best_placement = placement;
    }
  }
  if (!best_placement) {
    result.reason = "none of its tags is in view";
    return result;
  }
  const geometry::Rigid3 tag_from_marker = best_placement->marker_from_tag.inverse();
  result.cam_from_marker = best_tag.cam_from_tag * tag_from_marker;
  result.reprojection_px = best_tag.reprojection_px;
  const cv::Mat k = cameraMatrix(intrinsics), dist = distortion(intrinsics);
  if (result.tags.size() == 1) {
    result.covariance = poseCovariance(object, image, result.cam_from_marker, k, dist, options.corner_sigma_floor_px);
    if (best_tag.alternative_reprojection_px < INFINITY) {
      result.alternative = best_tag.alternative * tag_from_marker;
      result.alternative_reprojection_px = best_tag.alternative_reprojection_px;
      result.alternative_covariance = poseCovariance(object, image, *result.alternative, k, dist, options.corner_sigma_floor_px);
    }
    if (best_tag.ambiguous()) {
      result.status = MarkerStatus::ambiguous;
      result.reason = "one tag, its two pose solutions reproject alike (" + std::to_string(best_tag.reprojection_px) +
                      " and " + std::to_string(best_tag.alternative_reprojection_px) + " px)";
      return result;
    }
  } else {
    // All corners of all its tags at once; both IPPE solutions of the best tag are tried as the start.
    double best_error = INFINITY;
    for (const geometry::Rigid3& start : {best_tag.cam_from_tag, best_tag.alternative}) {
      cv::Mat rvec, tvec;
      toCv(start * tag_from_marker, rvec, tvec);
      cv::solvePnPRefineLM(object, image, k, dist, rvec, tvec);
      const double error = rmsReprojection(object, image, rvec, tvec, k, dist);
      if (error < best_error) {
        best_error = error;
        result.cam_from_marker = toRigid(rvec, tvec);
      }
    }
    result.reprojection_px = best_error;
    result.covariance = poseCovariance(object, image, result.cam_from_marker, k, dist, options.corner_sigma_floor_px);
  }
  if (result.reprojection_px > options.max_reprojection_px) {
    result.status = MarkerStatus::bad_fit;
    result.reason = "reprojection RMS " + std::to_string(result.reprojection_px) + " px above " +
                    std::to_string(options.max_reprojection_px) + " px";
    return result;
  }
  result.status = MarkerStatus::ok;
  return result;
}

}  // namespace hipnav::tracking::fiducial
