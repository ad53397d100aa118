#include "tracking/ir/ir_evaluation.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>

namespace hipnav::tracking::ir {

ErrorStats errorStats(const std::vector<double>& errors) {
  ErrorStats s;
  s.n = static_cast<int>(errors.size());
  if (errors.empty()) return s;
  double sum = 0;
  for (double e : errors) {
    sum += e;
    s.max = std::max(s.max, e);
  }
  s.mean = sum / s.n;
  double sq = 0;
  for (double e : errors) sq += (e - s.mean) * (e - s.mean);
  s.sd = s.n > 1 ? std::sqrt(sq / (s.n - 1)) : 0;
  return s;
}

IrEvaluation evaluateIrTracking(const std::vector<MeasuredPose>& measured, const std::vector<TruePose>& truth) {
  IrEvaluation result;
  std::map<std::uint64_t, const MeasuredPose*> by_frame;
  for (const auto& m : measured) by_frame[m.frame] = &m;
  std::vector<double> translation, rotation;
  // Settled dwell positions, in order: the move index and the sums of the measured and true origins.
  struct Dwell {
    int move;
    Eigen::Vector3d measured = Eigen::Vector3d::Zero(), truth = Eigen::Vector3d::Zero();
    int n = 0;
  };
  std::vector<Dwell> dwells;
  for (const auto& t : truth) {
    ++result.frames;
    const auto it = by_frame.find(t.frame);
    if (it == by_frame.end() || !it->second->ok) continue;
    ++result.tracked;
    const geometry::Rigid3& m = it->second->sensor_from_target;
    translation.push_back((m.translation() - t.sensor_from_target.translation()).norm());
    rotation.push_back(Eigen::AngleAxisd(m.rotation() * t.sensor_from_target.rotation().inverse()).angle() * 180 / 3.14159265358979323846);
    if (!t.settled) continue;
    if (dwells.empty() || dwells.back().move != t.hexapod_move) dwells.push_back({t.hexapod_move});
    dwells.back().measured += m.translation();
    dwells.back().truth += t.sensor_from_target.translation();
    ++dwells.back().n;
  }
  std::vector<double> displacement;
  for (size_t i = 1; i < dwells.size(); ++i) {
    const Dwell &a = dwells[i - 1], &b = dwells[i];
    if (b.move != a.move + 1) continue;  // a dwell was never tracked: no displacement across it
    const double measured_length = (b.measured / b.n - a.measured / a.n).norm();
    const double true_length = (b.truth / b.n - a.truth / a.n).norm();
    displacement.push_back(std::abs(measured_length - true_length));
  }
  result.displacement_mm = errorStats(displacement);
  result.translation_mm = errorStats(translation);
  result.rotation_deg = errorStats(rotation);
  return result;
}

}  // namespace hipnav::tracking::ir
