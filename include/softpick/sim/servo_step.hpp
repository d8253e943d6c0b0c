#pragma once
// The tracking law of the robot program's servo_linear (firmware/softpick.script,
// servo_track()), reproduced for the simulated controller: every control cycle
// the commanded pose moves toward the latest target by at most speed·dt
// (translation) and max_rot_speed·dt (rotation), both on one interpolation
// fraction so the path is the straight movel-like segment toward the target,
// and the joints are the IK solution closest to the previous ones. It has no
// end of its own: the caller stops it (new command, stop, watchdog).
//
// The translation's change of velocity per cycle is bounded by max_accel (a
// real arm cannot jump from rest to the belt's speed, and servoj smooths its
// target): when the PC's target updates come late and then catch up, the arm
// does not jerk — a jerk that would shake a held fruit out of the fingers.
#include <Eigen/Geometry>
#include <limits>

#include "softpick/sim/motion.hpp"
#include "softpick/sim/ur_kinematics.hpp"

namespace softpick::sim {

/// SERVO_MAX_ROT_SPEED_RAD_S of the script.
inline constexpr double kServoMaxRotSpeedRadS = 1.0;

class LinearServo {
 public:
  /// Starts at rest at FK(q_start). Throws InputError unless the speeds are > 0
  /// (max_joint_speed_rad_s may be infinite).
  LinearServo(const UrKinematics& kinematics, const JointVector& q_start_rad, double speed_m_s,
              double max_rot_speed_rad_s = kServoMaxRotSpeedRadS,
              double max_joint_speed_rad_s = std::numeric_limits<double>::infinity(),
              double max_accel_m_s2 = std::numeric_limits<double>::infinity());

  /// One control cycle of dt_s (> 0) toward `target`. The sample's velocities
  /// are the step divided by dt, so pose, velocity and joints agree. Throws
  /// GeometryError (state unchanged) when the target is not finite or the next
  /// pose has no IK solution or needs a joint faster than max_joint_speed (near a
  /// singularity, where the real robot would stop on its joint speed limit) —
  /// the script's ERR_UNREACHABLE — and InputError on a bad dt.
  const MotionSample& step(const Eigen::Isometry3d& target, double dt_s);
  const MotionSample& state() const noexcept { return state_; }
  double speed_m_s() const noexcept { return speed_m_s_; }

 private:
  UrKinematics kin_;
  double speed_m_s_;
  double max_rot_speed_rad_s_;
  double max_joint_speed_rad_s_;
  double max_accel_m_s2_;
  MotionSample state_;
  // Target velocity estimate (from the target's changes), for the smoothing.
  bool have_target_ = false;
  Eigen::Vector3d last_target_m_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d target_velocity_m_s_ = Eigen::Vector3d::Zero();
  double target_elapsed_s_ = 0;
};

}  // namespace softpick::sim
