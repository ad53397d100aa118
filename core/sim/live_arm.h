// The simulated arm commanded live by the workstation (scenario robot.control "workstation"): the robot::RobotArm
// interface over a SimulatedArm that the simulator steps along its own clock as it renders. Its camera poses then
// depend on the workstation's commands, so runs are no longer reproducible frame for frame: the recorded and
// offline paths keep the precomputed arm (robot.control "scenario").
#pragma once

#include <deque>
#include <mutex>

#include "robot/simulated_arm.h"

namespace hipnav::sim {

class LiveArm final : public robot::RobotArm {
 public:
  LiveArm(robot::ArmModel model, const robot::JointVector& start_rad, const robot::SimulatedArmOptions& options);

  // The joints at simulated time t: the arm is stepped forward to t (never back); an earlier t within the last
  // two seconds is read from its history (renderers of different streams ask out of order).
  robot::JointVector jointsAt(double t_s);

  const robot::ArmModel& model() const override { return model_; }
  robot::JointState state() const override;
  int addStateListener(std::function<void(const robot::JointState&)> listener) override;
  void removeStateListener(int id) override;
  robot::CommandResult moveToJoints(const robot::JointVector& goal_rad) override;
  robot::CommandResult moveToPose(const geometry::Rigid3& base_from_ee_goal) override;
  robot::CommandResult setJointVelocity(const robot::JointVector& velocity_rad_s) override;
  void stop() override;
  robot::CommandResult setCompliant(bool on) override;
  bool compliant() const override;

 private:
  robot::ArmModel model_;
  mutable std::mutex mutex_;
  robot::SimulatedArm arm_;
  double time_s_ = 0;
  std::deque<std::pair<double, robot::JointVector>> history_;  // (t, q) every step, the last two seconds
};

}  // namespace hipnav::sim
