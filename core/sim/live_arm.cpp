#include "sim/live_arm.h"

#include <algorithm>

namespace hipnav::sim {

constexpr double kStepS = 0.005;
constexpr double kHistoryS = 2.0;
constexpr std::size_t kMaxUnpublished = 2000;  // 10 s of steps: one jointsAt far ahead keeps the last 10 s

robot::Wrench pushWrench(const std::vector<ArmPush>& pushes, double t_s, const Eigen::Matrix3d& base_from_cam_rotation) {
  robot::Wrench w;
  for (const ArmPush& p : pushes)
    if (p.pushingAt(t_s)) {
      w.force_n += base_from_cam_rotation * p.force_n;
      w.torque_nm += base_from_cam_rotation * p.torque_nm;
    }
  return w;
}

bool pushCompliant(const std::vector<ArmPush>& pushes, double t_s) {
  return std::any_of(pushes.begin(), pushes.end(), [&](const ArmPush& p) { return p.compliantAt(t_s); });
}

LiveArm::LiveArm(robot::ArmModel model, const robot::JointVector& start_rad, const robot::SimulatedArmOptions& options,
                 std::vector<ArmPush> pushes, geometry::Rigid3 ee_from_cam)
    : model_(model), pushes_(std::move(pushes)), ee_from_cam_(ee_from_cam), arm_(std::move(model), start_rad, options) {
  history_.emplace_back(0.0, arm_.state().position_rad);
}

robot::JointVector LiveArm::jointsAt(double t_s) {
  robot::JointVector q;
  bool stepped = false;
  {
    std::lock_guard lock(mutex_);
    while (time_s_ + kStepS <= t_s + 1e-12) {
      // A scenario's push turns the arm compliant when it starts and holding when it has settled; a command in
      // between (stop, compliance off) wins until the next push.
      const bool pushing = !pushes_.empty() && pushCompliant(pushes_, time_s_);
      if (pushing && !was_pushing_ && !arm_.compliant()) compliant_for_push_ = arm_.setCompliant(true).accepted;
      if (!pushing && was_pushing_ && compliant_for_push_ && arm_.compliant()) arm_.setCompliant(false);
      if (!pushing) compliant_for_push_ = false;
      was_pushing_ = pushing;
      robot::Wrench w;
      if (pushing) w = pushWrench(pushes_, time_s_, (model_.forward(arm_.state().position_rad) * ee_from_cam_).rotationMatrix());
      if (time_s_ < hand_wrench_until_s_) {
        w.force_n += hand_wrench_.force_n;
        w.torque_nm += hand_wrench_.torque_nm;
      }
      arm_.setExternalWrench(w);
      arm_.step(kStepS);
      time_s_ += kStepS;
      history_.emplace_back(time_s_, arm_.state().position_rad);
      while (history_.size() > 2 && history_.front().first < time_s_ - kHistoryS) history_.pop_front();
      if (unpublished_.size() >= kMaxUnpublished) unpublished_.pop_front();  // the newest states matter most
      unpublished_.push_back(arm_.state());
      stepped = true;
    }
    if (t_s >= history_.back().first) {
      q = history_.back().second;
    } else if (t_s <= history_.front().first) {
      q = history_.front().second;
    } else {
      const auto after = std::lower_bound(history_.begin(), history_.end(), t_s, [](const auto& h, double t) { return h.first < t; });
      const auto before = after - 1;
      const double f = (t_s - before->first) / (after->first - before->first);
      q = (1 - f) * before->second + f * after->second;
    }
  }
  if (stepped) {
    // Whichever stream's thread gets here first publishes every state stepped so far, in time order.
    std::lock_guard lock(listeners_mutex_);
    std::deque<robot::JointState> states;
    {
      std::lock_guard state_lock(mutex_);
      states.swap(unpublished_);
    }
    for (const robot::JointState& state : states)
      for (const auto& [id, listener] : listeners_) listener(state);
  }
  return q;
}

void LiveArm::setExternalWrench(const robot::Wrench& wrench_base) {
  std::lock_guard lock(mutex_);
  hand_wrench_ = wrench_base;
  hand_wrench_until_s_ = time_s_ + kHandWrenchHoldS;
}

robot::JointState LiveArm::state() const {
  std::lock_guard lock(mutex_);
  return arm_.state();
}
int LiveArm::addStateListener(std::function<void(const robot::JointState&)> listener) {
  std::lock_guard lock(listeners_mutex_);
  listeners_[next_listener_] = std::move(listener);
  return next_listener_++;
}
void LiveArm::removeStateListener(int id) {
  std::lock_guard lock(listeners_mutex_);
  listeners_.erase(id);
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
  compliant_for_push_ = false;  // a stop is not undone by the push under way
  arm_.stop();
}
robot::CommandResult LiveArm::setCompliant(bool on) {
  std::lock_guard lock(mutex_);
  compliant_for_push_ = false;  // the workstation decides until the next push
  return arm_.setCompliant(on);
}
bool LiveArm::compliant() const {
  std::lock_guard lock(mutex_);
  return arm_.compliant();
}

}  // namespace hipnav::sim
