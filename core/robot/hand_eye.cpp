// Hand-eye calibration: OpenCV's cv::calibrateHandEye for the closed-form starts, our own Gauss-Newton for the
// refinement, and the simulated calibration run.
#include "robot/hand_eye.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <cmath>
#include <numbers>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <random>
#include <sstream>

#include "base/error.h"
#include "robot/inverse_kinematics.h"

namespace hipnav::robot {
namespace {

constexpr double kDeg = std::numbers::pi / 180;

cv::Mat toCv(const Eigen::Matrix3d& r) {
  cv::Mat m(3, 3, CV_64F);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m.at<double>(i, j) = r(i, j);
  return m;
}

cv::Mat toCv(const Eigen::Vector3d& t) {
  cv::Mat m(3, 1, CV_64F);
  for (int i = 0; i < 3; ++i) m.at<double>(i, 0) = t[i];
  return m;
}

// The pair's estimate of base_from_marker.
geometry::Rigid3 markerEstimate(const HandEyePair& pair, const geometry::Rigid3& ee_from_cam) {
  return pair.base_from_ee * ee_from_cam * pair.cam_from_marker;
}

// The mean pose of the pairs' marker estimates (quaternion average by the largest eigenvector, mean translation).
geometry::Rigid3 meanMarker(const std::vector<HandEyePair>& pairs, const geometry::Rigid3& ee_from_cam) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  for (const HandEyePair& pair : pairs) {
    const geometry::Rigid3 estimate = markerEstimate(pair, ee_from_cam);
    const Eigen::Vector4d q = estimate.rotation().coeffs();
    m += q * q.transpose();
    t += estimate.translation();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> solver(m);
  const Eigen::Vector4d q = solver.eigenvectors().col(3);
  return geometry::Rigid3(Eigen::Quaterniond(q[3], q[0], q[1], q[2]), t / static_cast<double>(pairs.size()));
}

void fillResiduals(const std::vector<HandEyePair>& pairs, HandEyeResult& r) {
  r.residual_mm.clear();
  r.residual_rad.clear();
  double sum_mm = 0, sum_rad = 0;
  r.max_mm = r.max_rad = 0;
  for (const HandEyePair& pair : pairs) {
    const geometry::Rigid3 estimate = markerEstimate(pair, r.ee_from_cam);
    const double mm = geometry::translationDistance(estimate, r.base_from_marker);
    const double rad = geometry::rotationDistance(estimate, r.base_from_marker);
    r.residual_mm.push_back(mm);
    r.residual_rad.push_back(rad);
    sum_mm += mm * mm;
    sum_rad += rad * rad;
    r.max_mm = std::max(r.max_mm, mm);
    r.max_rad = std::max(r.max_rad, rad);
  }
  const double n = static_cast<double>(pairs.size());
  r.rms_mm = std::sqrt(sum_mm / n);
  r.rms_rad = std::sqrt(sum_rad / n);
}

cv::HandEyeCalibrationMethod cvMethod(HandEyeMethod method) {
  switch (method) {
    case HandEyeMethod::park: return cv::CALIB_HAND_EYE_PARK;
    case HandEyeMethod::horaud: return cv::CALIB_HAND_EYE_HORAUD;
    case HandEyeMethod::andreff: return cv::CALIB_HAND_EYE_ANDREFF;
    case HandEyeMethod::daniilidis: return cv::CALIB_HAND_EYE_DANIILIDIS;
    case HandEyeMethod::tsai:
    case HandEyeMethod::best: break;
  }
  return cv::CALIB_HAND_EYE_TSAI;
}

// One closed-form solution; false when OpenCV fails or gives something that is not a rotation.
bool closedForm(const std::vector<HandEyePair>& pairs, HandEyeMethod method, geometry::Rigid3& ee_from_cam) {
  std::vector<cv::Mat> r_gripper2base, t_gripper2base, r_target2cam, t_target2cam;
  for (const HandEyePair& pair : pairs) {
    r_gripper2base.push_back(toCv(pair.base_from_ee.rotationMatrix()));
    t_gripper2base.push_back(toCv(pair.base_from_ee.translation()));
    r_target2cam.push_back(toCv(pair.cam_from_marker.rotationMatrix()));
    t_target2cam.push_back(toCv(pair.cam_from_marker.translation()));
  }
  cv::Mat r_cam2gripper, t_cam2gripper;
  try {
    cv::calibrateHandEye(r_gripper2base, t_gripper2base, r_target2cam, t_target2cam, r_cam2gripper, t_cam2gripper,
                         cvMethod(method));
  } catch (const cv::Exception&) {
    return false;
  }
  if (r_cam2gripper.rows != 3 || r_cam2gripper.cols != 3 || t_cam2gripper.total() != 3) return false;
  Eigen::Matrix3d r;
  Eigen::Vector3d t;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) r(i, j) = r_cam2gripper.at<double>(i, j);
    t[i] = t_cam2gripper.at<double>(i);
  }
  if (!r.allFinite() || !t.allFinite() || std::abs(r.determinant() - 1) > 1e-3 ||
      (r * r.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-3)
    return false;
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(r, Eigen::ComputeFullU | Eigen::ComputeFullV);
  ee_from_cam = geometry::Rigid3(Eigen::Matrix3d(svd.matrixU() * svd.matrixV().transpose()), t);
  return true;
}

using Vector12 = Eigen::Matrix<double, 12, 1>;

geometry::Rigid3 perturb(const geometry::Rigid3& pose, const Eigen::Matrix<double, 6, 1>& delta) {
  return pose * geometry::Rigid3::fromAxisAngle(delta.tail<3>(), delta.head<3>());
}

// Residuals of every pair: E_i = base_from_marker^-1 * base_from_ee_i * ee_from_cam * cam_from_marker_i, as
// [translation mm, rotation vector * scale].
Eigen::VectorXd refineResiduals(const std::vector<HandEyePair>& pairs, const geometry::Rigid3& x, const geometry::Rigid3& y,
                                double scale) {
  Eigen::VectorXd r(6 * static_cast<Eigen::Index>(pairs.size()));
  const geometry::Rigid3 y_inv = y.inverse();
  for (size_t i = 0; i < pairs.size(); ++i) {
    const geometry::Rigid3 e = y_inv * pairs[i].base_from_ee * x * pairs[i].cam_from_marker;
    r.segment<3>(6 * static_cast<Eigen::Index>(i)) = e.translation();
    r.segment<3>(6 * static_cast<Eigen::Index>(i) + 3) = e.rotationVector() * scale;
  }
  return r;
}

int refine(const std::vector<HandEyePair>& pairs, geometry::Rigid3& x, geometry::Rigid3& y, double scale) {
  Eigen::VectorXd r = refineResiduals(pairs, x, y, scale);
  double cost = r.squaredNorm();
  int iterations = 0;
  for (; iterations < 30; ++iterations) {
    Eigen::MatrixXd j(r.size(), 12);
    const double h = 1e-6;
    for (int k = 0; k < 12; ++k) {
      Eigen::Matrix<double, 6, 1> d = Eigen::Matrix<double, 6, 1>::Zero();
      d[k % 6] = k % 6 < 3 ? h * 100 : h;  // translation steps in mm, rotation steps in rad
      const double step = d[k % 6];
      const geometry::Rigid3 xp = k < 6 ? perturb(x, d) : x, yp = k < 6 ? y : perturb(y, d);
      const geometry::Rigid3 xm = k < 6 ? perturb(x, -d) : x, ym = k < 6 ? y : perturb(y, -d);
      j.col(k) = (refineResiduals(pairs, xp, yp, scale) - refineResiduals(pairs, xm, ym, scale)) / (2 * step);
    }
    const Eigen::Matrix<double, 12, 12> jtj = j.transpose() * j;
    const Vector12 delta = -jtj.ldlt().solve(j.transpose() * r);
    if (!delta.allFinite()) break;
    const geometry::Rigid3 x_new = perturb(x, delta.head<6>());
    const geometry::Rigid3 y_new = perturb(y, delta.tail<6>());
    const Eigen::VectorXd r_new = refineResiduals(pairs, x_new, y_new, scale);
    if (r_new.squaredNorm() >= cost) break;
    x = x_new;
    y = y_new;
    const double improvement = cost - r_new.squaredNorm();
    r = r_new;
    cost = r.squaredNorm();
    if (improvement < 1e-12 * (1 + cost) || delta.norm() < 1e-10) {
      ++iterations;
      break;
    }
  }
  return iterations;
}

std::string degrees(double rad) {
  std::ostringstream s;
  s.precision(1);
  s << std::fixed << rad / kDeg << " deg";
  return s.str();
}

}  // namespace

const char* handEyeMethodName(HandEyeMethod method) {
  switch (method) {
    case HandEyeMethod::best: return "best";
    case HandEyeMethod::tsai: return "tsai";
    case HandEyeMethod::park: return "park";
    case HandEyeMethod::horaud: return "horaud";
    case HandEyeMethod::andreff: return "andreff";
    case HandEyeMethod::daniilidis: return "daniilidis";
  }
  return "unknown";
}

HandEyeMethod handEyeMethodFromName(const std::string& name) {
  for (HandEyeMethod m : {HandEyeMethod::best, HandEyeMethod::tsai, HandEyeMethod::park, HandEyeMethod::horaud,
                          HandEyeMethod::andreff, HandEyeMethod::daniilidis})
    if (name == handEyeMethodName(m)) return m;
  throw InvalidInput("unknown hand-eye method '" + name + "' (best, tsai, park, horaud, andreff or daniilidis)");
}

void HandEyeOptions::validate() const {
  if (min_pairs < 3) throw InvalidInput("hand-eye options: min_pairs must be at least 3 (two independent motions)");
  if (!(min_rotation_spread_rad >= 0) || !(min_axis_spread_rad >= 0))
    throw InvalidInput("hand-eye options: the minimum rotation spreads must not be negative");
  if (!(rotation_scale_mm > 0)) throw InvalidInput("hand-eye options: rotation_scale_mm must be positive");
  if (!(axis_min_rotation_rad > 0)) throw InvalidInput("hand-eye options: axis_min_rotation_rad must be positive");
}

MotionSpread motionSpread(const std::vector<HandEyePair>& pairs, double axis_min_rotation_rad) {
  MotionSpread spread;
  std::vector<Eigen::Vector3d> axes;
  for (size_t i = 0; i < pairs.size(); ++i)
    for (size_t j = i + 1; j < pairs.size(); ++j) {
      const geometry::Rigid3 relative = pairs[i].base_from_ee.inverse() * pairs[j].base_from_ee;
      const double angle = relative.rotationAngle();
      spread.rotation_rad = std::max(spread.rotation_rad, angle);
      if (angle > axis_min_rotation_rad) axes.push_back(relative.rotationVector().normalized());
    }
  for (size_t i = 0; i < axes.size(); ++i)
    for (size_t j = i + 1; j < axes.size(); ++j) {
      const double c = std::min(1.0, std::abs(axes[i].dot(axes[j])));
      spread.axis_rad = std::max(spread.axis_rad, std::acos(c));
    }
  return spread;
}

HandEyeResult calibrateHandEye(const std::vector<HandEyePair>& pairs, const HandEyeOptions& options) {
  options.validate();
  if (static_cast<int>(pairs.size()) < options.min_pairs)
    throw InvalidInput("hand-eye calibration: " + std::to_string(pairs.size()) + " pairs, at least " +
                       std::to_string(options.min_pairs) + " are needed");
  const MotionSpread spread = motionSpread(pairs, options.axis_min_rotation_rad);
  if (spread.rotation_rad < options.min_rotation_spread_rad)
    throw InvalidInput("hand-eye calibration: degenerate motion: the flange turned by at most " +
                       degrees(spread.rotation_rad) + " between two poses, at least " +
                       degrees(options.min_rotation_spread_rad) +
                       " is needed (tilt the camera about different axes between the poses)");
  if (spread.axis_rad < options.min_axis_spread_rad)
    throw InvalidInput("hand-eye calibration: degenerate motion: every rotation between the flange poses is about "
                       "nearly the same axis (largest angle between the axes " + degrees(spread.axis_rad) +
                       ", at least " + degrees(options.min_axis_spread_rad) +
                       " is needed); the camera's offset along that axis cannot be found");

  HandEyeResult best;
  double best_score = std::numeric_limits<double>::infinity();
  std::vector<HandEyeMethod> methods;
  if (options.method == HandEyeMethod::best)
    methods = {HandEyeMethod::tsai, HandEyeMethod::park, HandEyeMethod::horaud, HandEyeMethod::andreff,
               HandEyeMethod::daniilidis};
  else
    methods = {options.method};
  std::vector<HandEyeMethodSummary> summaries;
  for (HandEyeMethod method : methods) {
    HandEyeMethodSummary summary;
    summary.method = method;
    HandEyeResult candidate;
    if (closedForm(pairs, method, candidate.ee_from_cam)) {
      candidate.base_from_marker = meanMarker(pairs, candidate.ee_from_cam);
      fillResiduals(pairs, candidate);
      summary.ok = true;
      summary.rms_mm = candidate.rms_mm;
      summary.rms_rad = candidate.rms_rad;
      const double score = candidate.rms_mm + candidate.rms_rad * options.rotation_scale_mm;
      if (score < best_score) {
        best_score = score;
        best = candidate;
        best.method = method;
      }
    }
    summaries.push_back(summary);
  }
  if (!std::isfinite(best_score))
    throw InvalidInput("hand-eye calibration: no closed-form method gave a solution (are the poses consistent?)");
  if (options.refine) {
    best.refine_iterations = refine(pairs, best.ee_from_cam, best.base_from_marker, options.rotation_scale_mm);
    best.refined = true;
    fillResiduals(pairs, best);
  }
  best.methods = summaries;
  best.pairs = static_cast<int>(pairs.size());
  best.rotation_spread_rad = spread.rotation_rad;
  best.axis_spread_rad = spread.axis_rad;
  return best;
}

void HandEyeSimulationOptions::validate() const {
  if (pairs < 1) throw InvalidInput("hand-eye simulation: pairs must be at least 1");
  if (!(distance_mm > 0) || !(distance_jitter_mm >= 0) || distance_jitter_mm >= distance_mm)
    throw InvalidInput("hand-eye simulation: distance_mm must be positive and larger than distance_jitter_mm");
  if (!(view_cone_rad >= 0 && view_cone_rad < std::numbers::pi / 2) || !(roll_rad >= 0))
    throw InvalidInput("hand-eye simulation: view_cone_rad must be in [0, 90 deg) and roll_rad not negative");
  if (!(marker_noise_mm >= 0) || !(marker_noise_rad >= 0) || !(flange_noise_mm >= 0) || !(flange_noise_rad >= 0))
    throw InvalidInput("hand-eye simulation: the noise levels must not be negative");
}

HandEyeSimulation simulateHandEyePairs(const ArmModel& arm, const HandEyeSimulationOptions& options) {
  options.validate();
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  auto noise = [&](double mm, double rad) {
    const Eigen::Vector3d t(gauss(rng) * mm, gauss(rng) * mm, gauss(rng) * mm);
    const Eigen::Vector3d w(gauss(rng) * rad, gauss(rng) * rad, gauss(rng) * rad);
    return geometry::Rigid3::fromAxisAngle(w, t);
  };
  HandEyeSimulation sim;
  sim.ee_from_cam = options.ee_from_cam;
  sim.base_from_marker = options.base_from_marker;
  const geometry::Rigid3 cam_from_ee = options.ee_from_cam.inverse();
  JointVector seed;
  seed << 0, 30 * kDeg, 0, -60 * kDeg, 0, 60 * kDeg, 0;
  IkOptions ik;
  ik.max_restarts = 4;
  ik.limit_margin_rad = 5 * kDeg;
  int attempts = 0;
  while (static_cast<int>(sim.pairs.size()) < options.pairs) {
    if (++attempts > 50 * options.pairs)
      throw InvalidInput("hand-eye simulation: the arm reaches too few views of the marker (is it within reach?)");
    // A view direction within the cone about the marker's +z, a distance, a roll.
    const double polar = options.view_cone_rad * std::sqrt(0.5 * (unit(rng) + 1));
    const double azimuth = std::numbers::pi * unit(rng);
    const Eigen::Vector3d dir_in_marker(std::sin(polar) * std::cos(azimuth), std::sin(polar) * std::sin(azimuth),
                                        std::cos(polar));
    const double distance = options.distance_mm + options.distance_jitter_mm * unit(rng);
    const double roll = options.roll_rad * unit(rng);
    // Camera z towards the marker, x roughly along the marker's x, then rolled.
    const Eigen::Vector3d z = -dir_in_marker;
    Eigen::Vector3d x = Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitX().dot(z) * z;
    x.normalize();
    Eigen::Matrix3d r;
    r.col(0) = x;
    r.col(1) = z.cross(x);
    r.col(2) = z;
    r = r * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const geometry::Rigid3 marker_from_cam(r, dir_in_marker * distance);
    const geometry::Rigid3 base_from_cam = options.base_from_marker * marker_from_cam;
    const IkResult solution = solveIk(arm, base_from_cam * cam_from_ee, seed, ik);
    if (!solution.converged()) continue;
    const geometry::Rigid3 base_from_ee = arm.forward(solution.q);
    HandEyePair pair;
    pair.base_from_ee = base_from_ee * noise(options.flange_noise_mm, options.flange_noise_rad);
    pair.cam_from_marker = (base_from_ee * options.ee_from_cam).inverse() * options.base_from_marker *
                           noise(options.marker_noise_mm, options.marker_noise_rad);
    sim.pairs.push_back(pair);
    sim.joints_rad.push_back(solution.q);
    seed = solution.q;  // the next view from here: the arm moves little between views
  }
  return sim;
}

}  // namespace hipnav::robot
