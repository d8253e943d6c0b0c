#include "softpick/sim/servo_step.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "softpick/core/errors.hpp"
#include "softpick/core/pose.hpp"

namespace softpick::sim {

LinearServo::LinearServo(const UrKinematics& kinematics, const JointVector& q_start_rad, double speed_m_s,
                         double max_rot_speed_rad_s, double max_joint_speed_rad_s, double max_accel_m_s2)
    : kin_(kinematics),
      speed_m_s_(speed_m_s),
      max_rot_speed_rad_s_(max_rot_speed_rad_s),
      max_joint_speed_rad_s_(max_joint_speed_rad_s),
      max_accel_m_s2_(max_accel_m_s2) {
  if (std::isnan(max_accel_m_s2) || !(max_accel_m_s2 > 0))
    throw InputError(fmt::format("servo: acceleration limit {} m/s² must be > 0", max_accel_m_s2));
  if (!std::isfinite(speed_m_s) || !(speed_m_s > 0) || !std::isfinite(max_rot_speed_rad_s) ||
      !(max_rot_speed_rad_s > 0) || std::isnan(max_joint_speed_rad_s) || !(max_joint_speed_rad_s > 0))
    throw InputError(fmt::format("servo: speed {} m/s, rotation speed {} rad/s and joint speed {} rad/s must be > 0 "
                                 "(the first two finite)",
                                 speed_m_s, max_rot_speed_rad_s, max_joint_speed_rad_s));
  state_.pose = kin_.forward(q_start_rad);
  state_.q_rad = q_start_rad;
  state_.qd_rad_s = JointVector{};
}

const MotionSample& LinearServo::step(const Eigen::Isometry3d& target, double dt_s) {
  if (!std::isfinite(dt_s) || !(dt_s > 0)) throw InputError(fmt::format("servo: dt = {} s must be finite and > 0", dt_s));
  if (!target.matrix().allFinite()) throw GeometryError("servo: target pose is not finite");
  const auto segment = CartesianSegment::between(state_.pose, target);
  const double dist_m = segment.length_m();
  const double ang_rad = segment.angle_rad();
  // One fraction for both, as the script: the tighter of the two limits wins.
  double alpha = 1.0;
  if (dist_m > speed_m_s_ * dt_s) alpha = speed_m_s_ * dt_s / dist_m;
  if (ang_rad > max_rot_speed_rad_s_ * dt_s) alpha = std::min(alpha, max_rot_speed_rad_s_ * dt_s / ang_rad);
  Eigen::Isometry3d next_pose = alpha < 1.0 ? segment.at(alpha) : target;
  Eigen::Vector3d v_next = segment.translation_m() * (alpha / dt_s);
  if (std::isfinite(max_accel_m_s2_)) {
    // servoj-like smoothing: follow the target's own velocity (estimated from
    // how its register moves) plus a closing velocity that can always brake in
    // time (√(2·a·e)), within the acceleration bound — no jerk when the PC's
    // updates come late and catch up, and no overshoot.
    target_elapsed_s_ += dt_s;
    const Eigen::Vector3d target_p = target.translation();
    if (have_target_ && (target_p - last_target_m_).norm() > 1e-9) {
      const Eigen::Vector3d v_meas = (target_p - last_target_m_) / target_elapsed_s_;
      target_velocity_m_s_ = 0.5 * (target_velocity_m_s_ + v_meas);
      target_elapsed_s_ = 0;
    } else if (target_elapsed_s_ > 0.05) {
      target_velocity_m_s_.setZero();  // the target has stopped
    }
    last_target_m_ = target_p;
    have_target_ = true;
    const Eigen::Vector3d e = target_p - state_.pose.translation();
    const double d = e.norm();
    Eigen::Vector3d v_des = target_velocity_m_s_;
    if (d > 1e-12) v_des += e / d * std::min(d / dt_s, std::sqrt(max_accel_m_s2_ * d));
    if (v_des.norm() > speed_m_s_) v_des *= speed_m_s_ / v_des.norm();
    const Eigen::Vector3d dv = v_des - state_.linear_velocity_m_s;
    v_next = dv.norm() > max_accel_m_s2_ * dt_s ? Eigen::Vector3d(state_.linear_velocity_m_s + dv * (max_accel_m_s2_ * dt_s / dv.norm()))
                                                : v_des;
    next_pose.translation() = state_.pose.translation() + v_next * dt_s;
  }
  const JointVector q_prev = *state_.q_rad;
  const IkResult ik = kin_.try_closest_ik(next_pose, q_prev);
  if (!ik)
    throw GeometryError(fmt::format("servo: next pose {} has no IK solution: {}",
                                    format_ur_pose(ur_pose_from_isometry(next_pose)), ik.reason));
  MotionSample next;
  next.pose = next_pose;
  next.linear_velocity_m_s = v_next;
  next.angular_velocity_rad_s = segment.rotation_vector_rad() * (alpha / dt_s);
  JointVector qd{};
  for (std::size_t j = 0; j < 6; ++j) {
    qd[j] = ((*ik.q_rad)[j] - q_prev[j]) / dt_s;
    if (!(std::abs(qd[j]) <= max_joint_speed_rad_s_))
      throw GeometryError(fmt::format("servo: next pose {} needs joint {} at {:.2f} rad/s > {:.2f} rad/s (singularity)",
                                      format_ur_pose(ur_pose_from_isometry(next_pose)), j + 1, qd[j],
                                      max_joint_speed_rad_s_));
  }
  next.q_rad = *ik.q_rad;
  next.qd_rad_s = qd;
  state_ = next;
  return state_;
}

}  // namespace softpick::sim
