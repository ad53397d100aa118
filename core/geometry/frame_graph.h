// A graph of named coordinate frames joined by timestamped rigid transforms, resolved along any path.
#pragma once

#include <map>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "base/time.h"
#include "geometry/pose_covariance.h"
#include "geometry/rigid3.h"

namespace hipnav::geometry {

enum class FrameStatus {
  ok,
  unknown_frame,  // a frame name was never set
  no_path,        // the frames exist but no chain of transforms joins them
  stale,          // a path exists but an edge on every path is older than the age limit
};
const char* frameStatusName(FrameStatus status);

struct FrameLookup {
  FrameStatus status = FrameStatus::no_path;
  Rigid3 dst_from_src;              // meaningful only when ok()
  std::vector<std::string> path;    // frames from dst to src, both included (empty when no path)
  std::optional<TimePoint> oldest;  // stamp of the oldest non-static edge on the path
  // Of dst_from_src, the edges' errors taken as independent; absent when an edge on the path carries none (its
  // error is unknown, so nothing can be predicted from the chain). Resolved at a time `now`, a moving edge measured
  // before or after it also carries the motion in between (see FrameGraph), or none when its motion is unknown.
  std::optional<PoseCovariance> covariance;
  std::string message;              // for anything but ok: which frame or edge is missing or stale

  bool ok() const { return status == FrameStatus::ok; }
};

// How fast an edge was changing when it was last set: from its two latest poses, no further apart than
// kMaxMotionGapS (else unknown).
struct EdgeMotion {
  double turn_rad_s = 0;   // the rotation's rate
  double speed_mm_s = 0;   // the src origin's speed in dst
};
constexpr double kMaxMotionGapS = 0.3;

// Not thread-safe: one thread (the processing loop) owns a graph; others receive lookups.
// A time-stamped edge resolved at another time `now` has moved by about its rate times |now - stamp| (a drill
// swinging at 150 deg/s turns 1.6 deg between a pv frame and the ToF frame 11 ms later): its covariance grows by that
// motion, 1 sigma per axis, so the chain's predicted error covers it, and it is unknown (no covariance) while the
// edge's rate is (its first pose after a gap, resolved at another time).
class FrameGraph {
 public:
  // Adds or replaces the transform between two frames (either direction replaces the edge), with its covariance
  // when its error is known. Throws InvalidInput when a name is empty or dst == src.
  void setTransform(std::string_view dst, std::string_view src, const Rigid3& dst_from_src, TimePoint stamp,
                    const std::optional<PoseCovariance>& covariance = std::nullopt);
  // A transform that never goes stale (calibrations, plan registrations).
  void setStaticTransform(std::string_view dst, std::string_view src, const Rigid3& dst_from_src,
                          const std::optional<PoseCovariance>& covariance = std::nullopt);
  // Returns false when there was no such edge.
  bool removeTransform(std::string_view a, std::string_view b);
  void clear();

  bool hasFrame(std::string_view name) const;
  std::vector<std::string> frames() const;

  // Resolves dst_from_src along the path with the fewest edges, ignoring age.
  FrameLookup resolve(std::string_view dst, std::string_view src) const;
  // As above, but only through edges no older than max_age at `now` (nor newer by more than max_age: a clock is
  // wrong). When every path has a stale edge, the status
  // is stale and the message names the stale edges and their ages.
  FrameLookup resolve(std::string_view dst, std::string_view src, TimePoint now, Duration max_age) const;

 private:
  struct Edge {
    std::string dst;
    std::string src;
    Rigid3 dst_from_src;
    TimePoint stamp;
    bool is_static = false;
    std::optional<PoseCovariance> covariance;  // of dst_from_src
    std::optional<EdgeMotion> motion;          // unknown for static edges and a first pose
  };
  struct LastPose {
    Rigid3 dst_from_src;  // in the edge's orientation at the time
    std::string dst;
    TimePoint stamp;
  };
  using EdgeKey = std::pair<std::string, std::string>;  // ordered pair (smaller name first)

  void insert(std::string_view dst, std::string_view src, const Rigid3& dst_from_src, TimePoint stamp,
              bool is_static, const std::optional<PoseCovariance>& covariance);
  const Edge& edge(const std::string& a, const std::string& b) const;
  std::vector<std::string> shortestPath(const std::string& dst, const std::string& src,
                                        const std::optional<TimePoint>& now, Duration max_age) const;
  FrameLookup compose(const std::vector<std::string>& path, const std::optional<TimePoint>& now) const;
  // The edge's covariance resolved at `now`, with its motion since (or until) its stamp.
  std::optional<PoseCovariance> covarianceAt(const Edge& e, const std::optional<TimePoint>& now) const;
  std::set<std::string> reachable(const std::string& from) const;

  std::map<EdgeKey, Edge> edges_;
  std::map<EdgeKey, LastPose> last_pose_;  // kept when an edge is removed: its rate once it is seen again
  std::map<std::string, std::set<std::string>, std::less<>> neighbours_;
};

}  // namespace hipnav::geometry
