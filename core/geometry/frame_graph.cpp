// FrameGraph: breadth-first search over named frames, freshest-path first.
#include "geometry/frame_graph.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <sstream>

#include "base/error.h"

namespace hipnav::geometry {
namespace {

std::string joinNames(const std::set<std::string>& names) {
  std::string out;
  for (const auto& name : names) out += (out.empty() ? "" : ", ") + name;
  return out;
}

// A stamp from the future by more than the age limit means a clock is wrong: not fresh either.
bool isFresh(bool is_static, TimePoint stamp, const std::optional<TimePoint>& now, Duration max_age) {
  return is_static || !now || (*now - stamp <= max_age && stamp - *now <= max_age);
}

// The rate between two poses of an edge, both dst_from_src: R' = Exp(dw) R over dt.
std::optional<EdgeMotion> motionBetween(const Rigid3& before, TimePoint before_stamp, const Rigid3& after, TimePoint after_stamp) {
  const double dt = toSeconds(after_stamp - before_stamp);
  if (!(dt > 0) || dt > kMaxMotionGapS) return std::nullopt;
  const Rigid3 turn(after.rotationMatrix() * before.rotationMatrix().transpose(), Eigen::Vector3d::Zero());
  return EdgeMotion{turn.rotationAngle() / dt, (after.translation() - before.translation()).norm() / dt};
}

}  // namespace

const char* frameStatusName(FrameStatus status) {
  switch (status) {
    case FrameStatus::ok: return "ok";
    case FrameStatus::unknown_frame: return "unknown_frame";
    case FrameStatus::no_path: return "no_path";
    case FrameStatus::stale: return "stale";
  }
  return "unknown";
}

void FrameGraph::setTransform(std::string_view dst, std::string_view src, const Rigid3& dst_from_src,
                              TimePoint stamp, const std::optional<PoseCovariance>& covariance) {
  insert(dst, src, dst_from_src, stamp, false, covariance);
}

void FrameGraph::setStaticTransform(std::string_view dst, std::string_view src, const Rigid3& dst_from_src,
                                    const std::optional<PoseCovariance>& covariance) {
  insert(dst, src, dst_from_src, TimePoint{}, true, covariance);
}

void FrameGraph::insert(std::string_view dst, std::string_view src, const Rigid3& dst_from_src, TimePoint stamp,
                        bool is_static, const std::optional<PoseCovariance>& covariance) {
  if (dst.empty() || src.empty()) throw InvalidInput("frame graph: frame names must not be empty");
  if (dst == src) throw InvalidInput("frame graph: a transform from '" + std::string(src) + "' to itself");
  std::string d(dst), s(src);
  const EdgeKey key = d < s ? EdgeKey{d, s} : EdgeKey{s, d};
  if (covariance && !covariance->allFinite())
    throw InvalidInput("frame graph: the covariance of " + d + "_from_" + s + " is not finite");
  std::optional<EdgeMotion> motion;
  if (!is_static) {
    if (const auto last = last_pose_.find(key); last != last_pose_.end()) {
      const Rigid3 before = last->second.dst == d ? last->second.dst_from_src : last->second.dst_from_src.inverse();
      motion = motionBetween(before, last->second.stamp, dst_from_src, stamp);
    }
    last_pose_[key] = {dst_from_src, d, stamp};
  }
  edges_[key] = Edge{d, s, dst_from_src, stamp, is_static, covariance, motion};
  neighbours_[d].insert(s);
  neighbours_[s].insert(d);
}

bool FrameGraph::removeTransform(std::string_view a, std::string_view b) {
  std::string sa(a), sb(b);
  const EdgeKey key = sa < sb ? EdgeKey{sa, sb} : EdgeKey{sb, sa};
  if (edges_.erase(key) == 0) return false;
  auto drop = [this](const std::string& from, const std::string& to) {
    auto it = neighbours_.find(from);
    it->second.erase(to);
    if (it->second.empty()) neighbours_.erase(it);
  };
  drop(sa, sb);
  drop(sb, sa);
  return true;
}

void FrameGraph::clear() {
  edges_.clear();
  neighbours_.clear();
  last_pose_.clear();
}

bool FrameGraph::hasFrame(std::string_view name) const { return neighbours_.find(name) != neighbours_.end(); }

std::vector<std::string> FrameGraph::frames() const {
  std::vector<std::string> names;
  for (const auto& [name, _] : neighbours_) names.push_back(name);
  return names;
}

const FrameGraph::Edge& FrameGraph::edge(const std::string& a, const std::string& b) const {
  return edges_.at(a < b ? EdgeKey{a, b} : EdgeKey{b, a});
}

std::vector<std::string> FrameGraph::shortestPath(const std::string& dst, const std::string& src,
                                                  const std::optional<TimePoint>& now, Duration max_age) const {
  std::map<std::string, std::string> came_from{{src, ""}};
  std::deque<std::string> queue{src};
  while (!queue.empty()) {
    const std::string frame = queue.front();
    queue.pop_front();
    if (frame == dst) break;
    for (const auto& next : neighbours_.at(frame)) {
      if (came_from.count(next)) continue;
      const Edge& e = edge(frame, next);
      if (!isFresh(e.is_static, e.stamp, now, max_age)) continue;
      came_from[next] = frame;
      queue.push_back(next);
    }
  }
  if (!came_from.count(dst)) return {};
  std::vector<std::string> path;  // walks from dst back to src
  for (std::string frame = dst; !frame.empty(); frame = came_from.at(frame)) path.push_back(frame);
  return path;
}

std::optional<PoseCovariance> FrameGraph::covarianceAt(const Edge& e, const std::optional<TimePoint>& now) const {
  if (!e.covariance || e.is_static || !now || *now == e.stamp) return e.covariance;
  if (!e.motion) return std::nullopt;
  const double dt = std::abs(toSeconds(*now - e.stamp));
  PoseCovariance c = *e.covariance;
  c.diagonal().head<3>().array() += std::pow(e.motion->turn_rad_s * dt, 2);
  c.diagonal().tail<3>().array() += std::pow(e.motion->speed_mm_s * dt, 2);
  return c;
}

FrameLookup FrameGraph::compose(const std::vector<std::string>& path, const std::optional<TimePoint>& now) const {
  FrameLookup lookup;
  lookup.status = FrameStatus::ok;
  lookup.path = path;
  lookup.covariance = PoseCovariance::Zero();
  // path = [dst, f1, ..., src]: dst_from_src = dst_from_f1 * f1_from_f2 * ... * fn_from_src.
  for (size_t i = 0; i + 1 < path.size(); ++i) {
    const Edge& e = edge(path[i], path[i + 1]);
    const bool forward = e.dst == path[i];
    const Rigid3 step = forward ? e.dst_from_src : e.dst_from_src.inverse();
    const std::optional<PoseCovariance> covariance = covarianceAt(e, now);
    if (lookup.covariance && covariance)
      lookup.covariance = composeCovariance(lookup.dst_from_src, *lookup.covariance, step,
                                            forward ? *covariance : inverseCovariance(e.dst_from_src, *covariance));
    else
      lookup.covariance.reset();
    lookup.dst_from_src = lookup.dst_from_src * step;
    if (!e.is_static && (!lookup.oldest || e.stamp < *lookup.oldest)) lookup.oldest = e.stamp;
  }
  return lookup;
}

std::set<std::string> FrameGraph::reachable(const std::string& from) const {
  std::set<std::string> seen{from};
  std::deque<std::string> queue{from};
  while (!queue.empty()) {
    const std::string frame = queue.front();
    queue.pop_front();
    for (const auto& next : neighbours_.at(frame))
      if (seen.insert(next).second) queue.push_back(next);
  }
  return seen;
}

FrameLookup FrameGraph::resolve(std::string_view dst, std::string_view src) const {
  return resolve(dst, src, TimePoint{}, Duration::max());
}

FrameLookup FrameGraph::resolve(std::string_view dst_view, std::string_view src_view, TimePoint now,
                                Duration max_age) const {
  const std::string dst(dst_view), src(src_view);
  FrameLookup lookup;
  for (const auto& name : {dst, src}) {
    if (!hasFrame(name) && dst != src) {
      lookup.status = FrameStatus::unknown_frame;
      lookup.message = "no transform involves frame '" + name + "' (missing " + dst + "_from_" + src + ")";
      return lookup;
    }
  }
  if (dst == src) {
    lookup.status = FrameStatus::ok;
    lookup.path = {dst};
    lookup.covariance = PoseCovariance::Zero();  // the identity, exactly
    return lookup;
  }
  const bool check_age = max_age != Duration::max();
  const std::optional<TimePoint> age_reference = check_age ? std::optional<TimePoint>(now) : std::nullopt;

  if (auto fresh = shortestPath(dst, src, age_reference, max_age); !fresh.empty()) return compose(fresh, age_reference);

  auto any = check_age ? shortestPath(dst, src, std::nullopt, max_age) : std::vector<std::string>{};
  if (any.empty()) {
    std::ostringstream os;
    os << "no chain of transforms joins '" << dst << "' and '" << src << "': '" << dst << "' reaches {"
       << joinNames(reachable(dst)) << "}, '" << src << "' reaches {" << joinNames(reachable(src)) << "}";
    lookup.status = FrameStatus::no_path;
    lookup.message = os.str();
    return lookup;
  }

  lookup = compose(any, age_reference);
  lookup.status = FrameStatus::stale;
  std::ostringstream os;
  os << dst << "_from_" << src << " is stale:";
  for (size_t i = 0; i + 1 < any.size(); ++i) {
    const Edge& e = edge(any[i], any[i + 1]);
    if (isFresh(e.is_static, e.stamp, now, max_age)) continue;
    os << ' ' << e.dst << "_from_" << e.src << " is " << toMilliseconds(now - e.stamp) << " ms old";
  }
  os << " (limit " << toMilliseconds(max_age) << " ms)";
  lookup.message = os.str();
  return lookup;
}

}  // namespace hipnav::geometry
