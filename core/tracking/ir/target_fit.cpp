// Identification by inter-sphere distances (backtracking over the spheres, one may be hidden) and the rigid fit.
#include "tracking/ir/target_fit.h"

#include <algorithm>
#include <cmath>
#include <Eigen/Geometry>
#include <cstdio>
#include <limits>

#include "base/error.h"
#include "geometry/paired_point.h"

namespace hipnav::tracking::ir {

void TargetFitOptions::validate() const {
  if (!(distance_tolerance_mm > 0) || !(max_rms_mm > 0)) throw InvalidInput("target fit: tolerances must be positive");
  if (!(max_residual_scale >= 1)) throw InvalidInput("target fit: max_residual_scale must be at least 1");
  if (max_search_steps < 1) throw InvalidInput("target fit: max_search_steps must be >= 1");
  if (max_points < 3) throw InvalidInput("target fit: max_points must be >= 3");
  if (!(max_predicted_error_mm > 0) || !(max_predicted_rotation_deg > 0))
    throw InvalidInput("target fit: max_predicted_error_mm and max_predicted_rotation_deg must be positive");
  if (!(default_point_sigma_mm > 0)) throw InvalidInput("target fit: default_point_sigma_mm must be positive");
}

const char* targetStatusName(TargetStatus status) {
  switch (status) {
    case TargetStatus::ok: return "ok";
    case TargetStatus::lost: return "lost";
    case TargetStatus::ambiguous: return "ambiguous";
    case TargetStatus::bad_fit: return "bad_fit";
    case TargetStatus::inconsistent: return "inconsistent";
    case TargetStatus::uncertain: return "uncertain";
  }
  return "?";
}

namespace {

struct Candidate {
  std::vector<int> points;  // per sphere, -1 hidden
  int seen = 0;
  double distance_error = 0;  // sum of squared differences from the design's distances (a cheap pre-score)
  double rms = 0;
  geometry::Rigid3 pose;
  std::string hidden_why;  // why the image explains the sphere left out ("" when all are seen)
};

// All assignments whose pairwise distances agree with the design, by depth-first search over the spheres.
class Matcher {
 public:
  Matcher(const std::vector<Eigen::Vector3d>& points, const std::vector<bool>& used, const model::IrTargetDefinition& target,
          const TargetFitOptions& options, bool may_hide)
      : points_(points), used_(used), target_(target), options_(options), n_(target.spheres_mm.size()),
        assignment_(n_, -1), may_hide_(may_hide) {
    const size_t m = points.size();
    distance_.resize(m * m);
    for (size_t i = 0; i < m; ++i)
      for (size_t j = 0; j < m; ++j) distance_[i * m + j] = (points[i] - points[j]).norm();
  }

  std::vector<Candidate> run() {
    search(0, 0);
    return found_;
  }
  bool exhausted() const { return steps_ >= options_.max_search_steps; }

 private:
  void search(size_t sphere, int hidden) {
    if (++steps_ >= options_.max_search_steps) return;
    if (sphere == n_) {
      if (static_cast<int>(n_) - hidden < 3) return;
      Candidate c{assignment_, static_cast<int>(n_) - hidden, 0, 0, {}, {}};
      const size_t m = points_.size();
      for (size_t a = 0; a < n_; ++a)
        for (size_t b = a + 1; b < n_; ++b)
          if (assignment_[a] >= 0 && assignment_[b] >= 0) {
            const double e = distance_[static_cast<size_t>(assignment_[a]) * m + static_cast<size_t>(assignment_[b])] -
                             (target_.spheres_mm[a] - target_.spheres_mm[b]).norm();
            c.distance_error += e * e;
          }
      found_.push_back(std::move(c));
      if (found_.size() >= 10000) steps_ = options_.max_search_steps;  // a frame of glints: give up, bounded memory
      return;
    }
    const size_t m = points_.size();
    for (size_t p = 0; p < m; ++p) {
      if (used_[p]) continue;
      if (++steps_ >= options_.max_search_steps) return;  // counted per point tried: a bound on the work
      bool fits = true;
      for (size_t s = 0; s < sphere && fits; ++s) {
        const int q = assignment_[s];
        if (q < 0) continue;
        if (q == static_cast<int>(p)) fits = false;
        else {
          const double design = (target_.spheres_mm[sphere] - target_.spheres_mm[s]).norm();
          fits = std::abs(distance_[p * m + static_cast<size_t>(q)] - design) <= options_.distance_tolerance_mm;
        }
      }
      if (!fits) continue;
      assignment_[sphere] = static_cast<int>(p);
      search(sphere + 1, hidden);
      assignment_[sphere] = -1;
    }
    if (may_hide_ && n_ >= 4 && hidden == 0) search(sphere + 1, hidden + 1);
  }

  const std::vector<Eigen::Vector3d>& points_;
  const std::vector<bool>& used_;
  const model::IrTargetDefinition& target_;
  const TargetFitOptions& options_;
  size_t n_;
  std::vector<int> assignment_;
  std::vector<double> distance_;
  std::vector<Candidate> found_;
  int steps_ = 0;
  bool may_hide_;
};

// The spheres an assignment uses: their design positions and the points measured for them, in sphere order.
struct Matched {
  std::vector<Eigen::Vector3d> design, measured;
  std::vector<size_t> point;  // index into the measured points
};
Matched matched(const std::vector<Eigen::Vector3d>& points, const model::IrTargetDefinition& target, const Candidate& c) {
  Matched m;
  for (size_t s = 0; s < c.points.size(); ++s)
    if (c.points[s] >= 0) {
      m.design.push_back(target.spheres_mm[s]);
      m.measured.push_back(points[static_cast<size_t>(c.points[s])]);
      m.point.push_back(static_cast<size_t>(c.points[s]));
    }
  return m;
}

bool fit(const std::vector<Eigen::Vector3d>& points, const model::IrTargetDefinition& target, Candidate& c) {
  const Matched m = matched(points, target, c);
  try {
    const auto r = geometry::registerPairedPoints(m.design, m.measured);
    c.pose = r.fixed_from_moving;
    c.rms = r.fre_mm;
    return true;
  } catch (const InvalidInput&) {
    return false;  // collinear points: no pose
  }
}

std::string mm(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.2f", value);
  return text;
}

// Two fits put the target in different places (more than 2 mm or 2 degrees apart).
bool differentPlacements(const Candidate& a, const Candidate& b) {
  const geometry::Rigid3 difference = a.pose.inverse() * b.pose;
  return difference.translation().norm() > 2.0 || difference.rotationAngle() * 180 / 3.14159265358979323846 > 2.0;
}

// A fit that leaves a sphere out stands only if the image explains why that sphere gave no point. Where the fit
// puts it on a point the fit itself uses, the geometry is impossible (two spheres in one place), whatever the image.
HiddenSphereVerdict hiddenSphereVerdict(const model::IrTargetDefinition& target, const Candidate& c,
                                        const std::vector<Eigen::Vector3d>& points, const SphereVisibility* visibility) {
  for (size_t s = 0; s < c.points.size(); ++s)
    if (c.points[s] < 0) {
      const Eigen::Vector3d hidden = c.pose * target.spheres_mm[s];
      for (int p : c.points)
        if (p >= 0 && (points[static_cast<size_t>(p)] - hidden).norm() < target.sphere_diameter_mm)
          return {false, "sphere " + std::to_string(s) + " would lie on a point the fit uses as another sphere"};
      if (!visibility) return {false, "no image to check the hidden sphere " + std::to_string(s) + " against"};
      HiddenSphereVerdict verdict = visibility->explainMissing(hidden, target.sphere_diameter_mm / 2);
      verdict.why = "sphere " + std::to_string(s) + ": " + verdict.why;
      return verdict;
    }
  return {true, ""};
}

// All assignments of the most spheres there are (all, else all but one), best distance agreement first.
std::vector<Candidate> candidatesFor(const model::IrTargetDefinition& target, const std::vector<Eigen::Vector3d>& points,
                                     const std::vector<bool>& used, const TargetFitOptions& options, std::string& failure) {
  std::vector<Candidate> candidates;
  for (bool hide : {false, true}) {
    if (hide && (!options.allow_one_hidden || !candidates.empty())) break;
    Matcher matcher(points, used, target, options, hide);
    candidates = matcher.run();
    if (matcher.exhausted()) {
      failure = "too many candidate points (" + std::to_string(points.size()) + ") to search";
      return {};
    }
  }
  std::sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) {
    return a.seen != b.seen ? a.seen > b.seen : a.distance_error < b.distance_error;
  });
  return candidates;
}

// The fit's covariance and its bounds at the target's origin.
void setUncertainty(TargetPose& pose, const model::IrTargetDefinition& target, const Candidate& c, const SpherePoints& measured,
                    const TargetFitOptions& options) {
  const Matched m = matched(measured.points, target, c);
  const Eigen::Matrix3d default_covariance = options.default_point_sigma_mm * options.default_point_sigma_mm * Eigen::Matrix3d::Identity();
  std::vector<Eigen::Matrix3d> covariances;
  for (size_t p : m.point) covariances.push_back(p < measured.covariances.size() ? measured.covariances[p] : default_covariance);
  const geometry::FitUncertainty u = geometry::fitUncertainty(c.pose, m.design, m.measured, covariances);
  pose.covariance = u.covariance;
  pose.residual_scale = u.residual_scale;
  pose.predicted_error_mm = geometry::predictedErrorMm(u.covariance, c.pose, Eigen::Vector3d::Zero());
  pose.predicted_rotation_deg = geometry::predictedRotationDeg(u.covariance);
}

TargetPose poseFor(const model::IrTargetDefinition& target, const SpherePoints& measured, const std::vector<bool>& used,
                   const TargetFitOptions& options) {
  const std::vector<Eigen::Vector3d>& points = measured.points;
  TargetPose result;
  result.target = target.name;
  result.point_of_sphere.assign(target.spheres_mm.size(), -1);
  std::vector<Candidate> candidates = candidatesFor(target, points, used, options, result.reason);
  if (!result.reason.empty()) return result;
  // The best two distinct assignments are fitted (the second for ambiguity): a permutation of the same points is
  // another pose. A fit that leaves a sphere out must have that sphere explained by the image; up to 64 such
  // fits are tried, so a wrong triangle that agrees better with the distances cannot hide the right one.
  std::vector<Candidate> fitted;
  std::string unexplained;
  int tried = 0;
  for (auto& c : candidates) {
    if (fitted.size() == 2 || tried == 64) break;
    if (!fitted.empty() && fitted.front().points == c.points) continue;
    if (!fit(points, target, c)) continue;
    if (c.seen < static_cast<int>(target.spheres_mm.size())) {
      ++tried;
      const HiddenSphereVerdict verdict = hiddenSphereVerdict(target, c, points, measured.visibility);
      if (!verdict.explained) {
        if (unexplained.empty()) unexplained = verdict.why;
        continue;
      }
      c.hidden_why = verdict.why;
    }
    fitted.push_back(c);
  }
  if (fitted.empty()) {
    if (!unexplained.empty()) {
      result.status = TargetStatus::inconsistent;
      result.reason = "a fit leaves a sphere out that the image does not explain (" + unexplained + "): likely a wrong triangle";
      return result;
    }
    result.reason = points.size() < 3 ? std::to_string(points.size()) + " sphere point(s), at least 3 needed"
                                      : "no 3 of " + std::to_string(points.size()) +
                                            " points have the target's inter-sphere distances";
    return result;
  }
  const bool partial = fitted.front().seen < static_cast<int>(target.spheres_mm.size());
  if (fitted.size() == 2 && fitted[1].seen == fitted[0].seen && fitted[1].rms < fitted[0].rms) std::swap(fitted[0], fitted[1]);
  const Candidate& best = fitted.front();
  result.point_of_sphere = best.points;
  result.spheres_used = best.seen;
  result.sensor_from_target = best.pose;
  result.rms_mm = best.rms;
  result.hidden_sphere = best.hidden_why;
  setUncertainty(result, target, best, measured, options);
  // Another assignment as complete and nearly as good that puts the target elsewhere (two targets alike in view,
  // a symmetric one, or two triangles the image explains): which one is right is a guess. A 3-point fit has only
  // 3 residual degrees of freedom, so its RMS separates less: the margin is wider there.
  if (fitted.size() == 2 && fitted[1].seen == best.seen && differentPlacements(best, fitted[1])) {
    const double margin = partial ? 2.5 * best.rms + 0.3 : 1.5 * best.rms + 0.3;
    if (fitted[1].rms < margin) {
      result.status = TargetStatus::ambiguous;
      result.reason = "two placements fit (RMS " + mm(best.rms) + " and " + mm(fitted[1].rms) + " mm, " +
                      mm((best.pose.inverse() * fitted[1].pose).translation().norm()) + " mm apart)";
      return result;
    }
  }
  if (best.rms > options.max_rms_mm && result.residual_scale > options.max_residual_scale) {
    result.status = TargetStatus::bad_fit;
    result.reason = "fit RMS " + mm(best.rms) + " mm above " + mm(options.max_rms_mm) + " mm and " + mm(result.residual_scale) +
                    " times what the centres' noise explains";
    return result;
  }
  if (result.predicted_error_mm > options.max_predicted_error_mm || result.predicted_rotation_deg > options.max_predicted_rotation_deg) {
    result.status = TargetStatus::uncertain;
    result.reason = "predicted error " + mm(result.predicted_error_mm) + " mm, " + mm(result.predicted_rotation_deg) +
                    " deg (budget " + mm(options.max_predicted_error_mm) + " mm, " + mm(options.max_predicted_rotation_deg) + " deg)";
    return result;
  }
  result.status = TargetStatus::ok;
  return result;
}

}  // namespace

TargetPose lostPose(const model::IrTargetDefinition& target, const std::string& reason) {
  TargetPose pose;
  pose.target = target.name;
  pose.reason = reason;
  pose.point_of_sphere.assign(target.spheres_mm.size(), -1);
  return pose;
}

std::vector<TargetPose> fitTargets(const SpherePoints& measured, const std::vector<model::IrTargetDefinition>& targets,
                                   const TargetFitOptions& options) {
  options.validate();
  const std::vector<Eigen::Vector3d>& points = measured.points;
  std::vector<TargetPose> poses;
  if (static_cast<int>(points.size()) > options.max_points) {
    for (const auto& target : targets)
      poses.push_back(lostPose(target, std::to_string(points.size()) + " candidate points, more than " +
                                           std::to_string(options.max_points) + ": a frame full of reflections"));
    return poses;
  }
  std::vector<bool> used(points.size(), false);
  for (const auto& target : targets) {
    TargetPose pose = poseFor(target, measured, used, options);
    if (pose.status == TargetStatus::ok)
      for (int p : pose.point_of_sphere)
        if (p >= 0) used[static_cast<size_t>(p)] = true;
    poses.push_back(std::move(pose));
  }
  return poses;
}

namespace {

struct LineFrame {
  Eigen::Vector3d origin;
  Eigen::Matrix3d axes;
};

// The closest point of the two lines a0-a1 and b0-b1, and the frame x = line a, z = a x b. `inside` says whether
// the closest points lie within both segments (the lines cross between their spheres: the opposite pairs).
bool lineFrame(const Eigen::Vector3d& a0, const Eigen::Vector3d& a1, const Eigen::Vector3d& b0, const Eigen::Vector3d& b1,
               LineFrame& out, bool* inside = nullptr) {
  const Eigen::Vector3d u = (a1 - a0).normalized(), v = (b1 - b0).normalized();
  const Eigen::Vector3d w0 = a0 - b0;
  const double b = u.dot(v), d = u.dot(w0), e = v.dot(w0);
  const double denom = 1 - b * b;
  if (denom < 1e-9) return false;  // parallel
  const double s = (b * e - d) / denom, t = (e - b * d) / denom;
  const Eigen::Vector3d pa = a0 + s * u, pb = b0 + t * v;
  if (inside) *inside = s >= 0 && s <= (a1 - a0).norm() && t >= 0 && t <= (b1 - b0).norm();
  out.origin = 0.5 * (pa + pb);
  const Eigen::Vector3d z = u.cross(v).normalized();
  out.axes << u, z.cross(u), z;
  return true;
}

}  // namespace

TargetPose linesPose(const std::vector<Eigen::Vector3d>& points, const model::IrTargetDefinition& target,
                     const TargetPose& identified) {
  TargetPose result = identified;
  if (target.spheres_mm.size() != 4 || identified.spheres_used != 4) {
    result.status = TargetStatus::lost;
    result.reason = "the lines method needs all 4 spheres";
    return result;
  }
  // The pairing of opposite spheres: the diagonals, whose lines cross between their spheres (for a planar target
  // all three pairings' lines meet; only the diagonals meet inside both segments). Ties: the crossing nearest
  // the spheres' centroid.
  const int pairings[3][4] = {{0, 1, 2, 3}, {0, 2, 1, 3}, {0, 3, 1, 2}};
  const auto& d = target.spheres_mm;
  const Eigen::Vector3d centroid = 0.25 * (d[0] + d[1] + d[2] + d[3]);
  int best = -1;
  double best_score = INFINITY;
  LineFrame design;
  for (int i = 0; i < 3; ++i) {
    LineFrame f;
    bool inside = false;
    const auto& p = pairings[i];
    if (!lineFrame(d[static_cast<size_t>(p[0])], d[static_cast<size_t>(p[1])], d[static_cast<size_t>(p[2])],
                   d[static_cast<size_t>(p[3])], f, &inside))
      continue;
    const double score = (inside ? 0 : 1e6) + (f.origin - centroid).norm();
    if (score < best_score) {
      best_score = score;
      best = i;
      design = f;
    }
  }
  auto at = [&](int sphere) { return points[static_cast<size_t>(identified.point_of_sphere[static_cast<size_t>(sphere)])]; };
  LineFrame measured;
  if (best < 0 || !lineFrame(at(pairings[best][0]), at(pairings[best][1]), at(pairings[best][2]), at(pairings[best][3]), measured)) {
    result.status = TargetStatus::lost;
    result.reason = "the lines through opposite spheres are parallel";
    return result;
  }
  // sensor_from_target maps the design's line frame onto the measured one; its RMS is over the four spheres.
  const geometry::Rigid3 sensor_from_lines(measured.axes, measured.origin), target_from_lines(design.axes, design.origin);
  result.sensor_from_target = sensor_from_lines * target_from_lines.inverse();
  double sum = 0;
  for (int sphere = 0; sphere < 4; ++sphere) sum += (result.sensor_from_target * d[static_cast<size_t>(sphere)] - at(sphere)).squaredNorm();
  result.rms_mm = std::sqrt(sum / 4);
  return result;
}

}  // namespace hipnav::tracking::ir
