// The simulated arm commanded live by the workstation (scenario robot.control "workstation"): the robot::RobotArm
// interface over a SimulatedArm that the simulator steps along its own clock as it renders. Its camera poses then
// depend on the workstation's commands, so runs are no longer reproducible frame for frame: the recorded and
// offline paths keep the precomputed arm (robot.control "scenario").
#pragma once

#include <deque>
#include <map>
#include <mutex>

#include "robot/simulated_arm.h"
#include "sim/scenario.h"

namespace hipnav::sim {

// The scenario's pushes at t as a wrench on the flange in the base frame (base_from_cam: the camera now).
robot::Wrench pushWrench(const std::vector<ArmPush>& pushes, double t_s, const Eigen::Matrix3d& base_from_cam_rotation);
bool pushCompliant(const std::vector<ArmPush>& pushes, double t_s);

class LiveArm final : public robot::RobotArm {
 public:
  // `pushes` (the scenario's hand guiding) act along the camera's axes (ee_from_cam: the camera on the flange).
  LiveArm(robot::ArmModel model, const robot::JointVector& start_rad, const robot::SimulatedArmOptions& options,
          std::vector<ArmPush> pushes = {}, geometry::Rigid3 ee_from_cam = {});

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
  // The simulated force/torque sensor: a hand on the camera (the window's drag), base frame, added to the
  // scenario's pushes. Moves the arm only in compliant mode. A dead man's switch: felt for kHandWrenchHoldS of
  // simulated time after it was set, so a sender must repeat it (a drag whose release was lost stops the arm).
  void setExternalWrench(const robot::Wrench& wrench_base);
  static constexpr double kHandWrenchHoldS = 0.15;

 private:
  robot::ArmModel model_;
  std::vector<ArmPush> pushes_;
  geometry::Rigid3 ee_from_cam_;
  mutable std::mutex mutex_;
  robot::SimulatedArm arm_;
  robot::Wrench hand_wrench_;
  double hand_wrench_until_s_ = -1;  // simulated time the hand's wrench lapses
  bool was_pushing_ = false;         // a scenario push was compliant at the last step
  bool compliant_for_push_ = false;  // that push switched compliance on (and switches it off at its end)
  // Listeners are called outside mutex_ (they may call state() or command the arm; not jointsAt, nor add or
  // remove listeners), with every step's state (5 ms) once and in time order, whichever stream's thread stepped
  // the arm; of one jointsAt that steps more than 10 s at once, the last 10 s.
  // Lock order: listeners_mutex_, then mutex_.
  std::mutex listeners_mutex_;
  std::map<int, std::function<void(const robot::JointState&)>> listeners_;
  int next_listener_ = 1;
  std::deque<robot::JointState> unpublished_;  // under mutex_: stepped, not yet given to the listeners
  double time_s_ = 0;
  std::deque<std::pair<double, robot::JointVector>> history_;  // (t, q) every step, the last two seconds
};

}  // namespace hipnav::sim
