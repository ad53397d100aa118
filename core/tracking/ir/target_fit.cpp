// Identification by inter-sphere distances (backtracking over the spheres, one may be hidden) and the rigid fit.
#include "tracking/ir/target_fit.h"

#include <algorithm>
#include <cmath>
#include <Eigen/Geometry>
#include <limits>

#include "base/error.h"
#include "geometry/paired_point.h"

namespace hipnav::tracking::ir {

void TargetFitOptions::validate() const {
  if (!(distance_tolerance_mm > 0) || !(max_rms_mm > 0)) throw InvalidInput("target fit: tolerances must be positive");
  if (max_search_steps < 1) throw InvalidInput("target fit: max_search_steps must be >= 1");
  if (max_points < 3) throw InvalidInput("target fit: max_points must be >= 3");
}

const char* targetStatusName(TargetStatus status) {
  switch (status) {
    case TargetStatus::ok: return "ok";
    case TargetStatus::lost: return "lost";
    case TargetStatus::ambiguous: return "ambiguous";
    case TargetStatus::bad_fit: return "bad_fit";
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
      Candidate c{assignment_, static_cast<int>(n_) - hidden, 0, 0, {}};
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

bool fit(const std::vector<Eigen::Vector3d>& points, const model::IrTargetDefinition& target, Candidate& c) {
  std::vector<Eigen::Vector3d> design, measured;
  for (size_t s = 0; s < c.points.size(); ++s)
    if (c.points[s] >= 0) {
      design.push_back(target.spheres_mm[s]);
      measured.push_back(points[static_cast<size_t>(c.points[s])]);
    }
  try {
    const auto r = geometry::registerPairedPoints(design, measured);
    c.pose = r.fixed_from_moving;
    c.rms = r.fre_mm;
    return true;
  } catch (const InvalidInput&) {
    return false;  // collinear points: no pose
  }
}

TargetPose poseFor(const model::IrTargetDefinition& target, const std::vector<Eigen::Vector3d>& points,
                   const std::vector<bool>& used, const TargetFitOptions& options) {
  TargetPose result;
  result.target = target.name;
  result.point_of_sphere.assign(target.spheres_mm.size(), -1);
  // All spheres first; only when no complete set exists, sets with one sphere hidden.
  std::vector<Candidate> candidates;
  for (bool hide : {false, true}) {
    if (hide && (!options.allow_one_hidden || !candidates.empty())) break;
    Matcher matcher(points, used, target, options, hide);
    candidates = matcher.run();
    if (matcher.exhausted()) {
      result.reason = "too many candidate points (" + std::to_string(points.size()) + ") to search";
      return result;
    }
  }
  // Cheapest first by the distance pre-score; only the best two are fitted (the second for ambiguity).
  std::sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) {
    return a.seen != b.seen ? a.seen > b.seen : a.distance_error < b.distance_error;
  });
  // The best two distinct assignments are fitted: a permutation of the same points is another pose.
  std::vector<Candidate> fitted;
  for (auto& c : candidates) {
    if (fitted.size() == 2) break;
    if (!fitted.empty() && fitted.front().points == c.points) continue;
    if (fit(points, target, c)) fitted.push_back(c);
  }
  if (fitted.empty()) {
    result.reason = points.size() < 3 ? std::to_string(points.size()) + " sphere point(s), at least 3 needed"
                                      : "no 3 of " + std::to_string(points.size()) +
                                            " points have the target's inter-sphere distances";
    return result;
  }
  if (fitted.size() == 2 && fitted[1].seen == fitted[0].seen && fitted[1].rms < fitted[0].rms) std::swap(fitted[0], fitted[1]);
  const Candidate& best = fitted.front();
  result.point_of_sphere = best.points;
  result.spheres_used = best.seen;
  result.sensor_from_target = best.pose;
  result.rms_mm = best.rms;
  // Another assignment as complete and nearly as good that puts the target elsewhere (two targets alike in view,
  // or a symmetric one): which one is right is a guess. One that agrees (a sphere seen twice) is no ambiguity.
  if (fitted.size() == 2 && fitted[1].seen == best.seen && fitted[1].rms < 1.5 * best.rms + 0.3) {
    const geometry::Rigid3 difference = best.pose.inverse() * fitted[1].pose;
    const double angle_deg = Eigen::AngleAxisd(difference.rotation()).angle() * 180 / 3.14159265358979323846;
    if (difference.translation().norm() > 2.0 || angle_deg > 2.0) {
      result.status = TargetStatus::ambiguous;
      result.reason = "two placements fit (RMS " + std::to_string(best.rms) + " and " + std::to_string(fitted[1].rms) +
                      " mm, " + std::to_string(difference.translation().norm()) + " mm apart)";
      return result;
    }
  }
  if (best.rms > options.max_rms_mm) {
    result.status = TargetStatus::bad_fit;
    result.reason = "fit RMS " + std::to_string(best.rms) + " mm above " + std::to_string(options.max_rms_mm) + " mm";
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

std::vector<TargetPose> fitTargets(const std::vector<Eigen::Vector3d>& points,
                                   const std::vector<model::IrTargetDefinition>& targets, const TargetFitOptions& options) {
  options.validate();
  std::vector<TargetPose> poses;
  if (static_cast<int>(points.size()) > options.max_points) {
    for (const auto& target : targets)
      poses.push_back(lostPose(target, std::to_string(points.size()) + " candidate points, more than " +
                                           std::to_string(options.max_points) + ": a frame full of reflections"));
    return poses;
  }
  std::vector<bool> used(points.size(), false);
  for (const auto& target : targets) {
    TargetPose pose = poseFor(target, points, used, options);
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
