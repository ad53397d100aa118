#include "sim/live_arm.h"

#include <algorithm>

namespace hipnav::sim {

constexpr double kStepS = 0.005;
constexpr double kHistoryS = 2.0;

LiveArm::LiveArm(robot::ArmModel model, const robot::JointVector& start_rad, const robot::SimulatedArmOptions& options)
    : model_(model), arm_(std::move(model), start_rad, options) {
  history_.emplace_back(0.0, arm_.state().position_rad);
}

robot::JointVector LiveArm::jointsAt(double t_s) {
  std::lock_guard lock(mutex_);
  while (time_s_ + kStepS <= t_s + 1e-12) {
    arm_.step(kStepS);
    time_s_ += kStepS;
    history_.emplace_back(time_s_, arm_.state().position_rad);
    while (history_.size() > 2 && history_.front().first < time_s_ - kHistoryS) history_.pop_front();
  }
  if (t_s >= history_.back().first) return history_.back().second;
  if (t_s <= history_.front().first) return history_.front().second;
  const auto after = std::lower_bound(history_.begin(), history_.end(), t_s, [](const auto& h, double t) { return h.first < t; });
  const auto before = after - 1;
  const double f = (t_s - before->first) / (after->first - before->first);
  return (1 - f) * before->second + f * after->second;
}

robot::JointState LiveArm::state() const {
  std::lock_guard lock(mutex_);
  return arm_.state();
}
int LiveArm::addStateListener(std::function<void(const robot::JointState&)> listener) {
  std::lock_guard lock(mutex_);
  return arm_.addStateListener(std::move(listener));
}
void LiveArm::removeStateListener(int id) {
  std::lock_guard lock(mutex_);
  arm_.removeStateListener(id);
}
robot::CommandResult LiveArm::moveToJoints(const robot::JointVector& goal_rad) {
  std::lock_guard lock(mutex_);
  return arm_.moveToJoints(goal_rad);
}
robot::CommandResult LiveArm::moveToPose(const geometry::Rigid3& base_from_ee_goal) {
  std::lock_guard lock(mutex_);
  return arm_.moveToPose(base_from_ee_goal);
}
robot::CommandResult LiveArm::setJointVelocity(const robot::JointVector& velocity_rad_s) {
  std::lock_guard lock(mutex_);
  return arm_.setJointVelocity(velocity_rad_s);
}
void LiveArm::stop() {
  std::lock_guard lock(mutex_);
  arm_.stop();
}
robot::CommandResult LiveArm::setCompliant(bool on) {
  std::lock_guard lock(mutex_);
  return arm_.setCompliant(on);
}
bool LiveArm::compliant() const {
  std::lock_guard lock(mutex_);
  return arm_.compliant();
}

}  // namespace hipnav::sim
