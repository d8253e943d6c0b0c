// The servo_linear law (LinearServo) on its own: per-cycle step bounds, exact
// arrival, consistent pose/velocity/joints, and refusal of unreachable targets.
#include <gtest/gtest.h>

#include "softpick/core/errors.hpp"
#include "softpick/core/pose.hpp"
#include "softpick/sim/servo_step.hpp"

using namespace softpick;
using namespace softpick::sim;

namespace {

const UrKinematics kKin{UrKinematicsParams::ur5e()};
const JointVector kSeed{1.57, -1.57, 1.57, -1.57, -1.57, 0.0};

JointVector start_q() { return kKin.closest_ik(isometry_from_ur_pose({0.0, -0.40, 0.45, M_PI, 0, 0}), kSeed); }

double angle_between(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle();
}

}  // namespace

TEST(LinearServo, StepsAreBoundedBySpeedAndArriveExactly) {
  const double dt = 0.002, v = 0.1;
  LinearServo servo(kKin, start_q(), v);
  const Eigen::Isometry3d target = isometry_from_ur_pose({0.05, -0.40, 0.45, M_PI, 0, 0});  // 50 mm along x
  Eigen::Isometry3d prev = servo.state().pose;
  int cycles = 0;
  while ((servo.state().pose.translation() - target.translation()).norm() > 0 && cycles < 1000) {
    const auto& s = servo.step(target, dt);
    const double step_m = (s.pose.translation() - prev.translation()).norm();
    EXPECT_LE(step_m, v * dt + 1e-12);
    // velocity = step / dt, and the joints reach the pose
    EXPECT_NEAR((s.linear_velocity_m_s * dt - (s.pose.translation() - prev.translation())).norm(), 0.0, 1e-12);
    EXPECT_LT((kKin.forward(*s.q_rad).translation() - s.pose.translation()).norm(), 1e-9);
    prev = s.pose;
    ++cycles;
  }
  // 50 mm at 0.2 mm per cycle: 250 cycles (a 251st when rounding leaves a sliver).
  EXPECT_GE(cycles, 250);
  EXPECT_LE(cycles, 251);
  EXPECT_LT((servo.state().pose.translation() - target.translation()).norm(), 1e-12);
  // Arrived: it stays put (and keeps running) on an unchanged target.
  servo.step(target, dt);
  EXPECT_LT(servo.state().linear_velocity_m_s.norm(), 1e-9);
}

TEST(LinearServo, RotationIsLimitedToOneRadianPerSecond) {
  const double dt = 0.002;
  LinearServo servo(kKin, start_q(), 0.5);
  Eigen::Isometry3d target = servo.state().pose;
  target.linear() = target.linear() * Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  for (int i = 0; i < 50; ++i) servo.step(target, dt);  // 0.1 s → 0.1 rad of the 0.2
  EXPECT_NEAR(angle_between(servo.state().pose, target), 0.1, 1e-9);
  EXPECT_NEAR(servo.state().angular_velocity_rad_s.norm(), kServoMaxRotSpeedRadS, 1e-9);
}

TEST(LinearServo, UnreachableOrNonFiniteTargetThrowsAndKeepsTheState) {
  LinearServo servo(kKin, start_q(), 0.5);
  const Eigen::Isometry3d before = servo.state().pose;
  // A servo fast enough to land on a target beyond the UR5e's reach in one step.
  LinearServo fast(kKin, start_q(), 1e3);
  EXPECT_THROW(fast.step(isometry_from_ur_pose({1.5, 0.0, 0.45, M_PI, 0, 0}), 0.002), GeometryError);
  EXPECT_TRUE(fast.state().pose.isApprox(before));
  Eigen::Isometry3d nan = before;
  nan.translation().x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(servo.step(nan, 0.002), GeometryError);
  EXPECT_TRUE(servo.state().pose.isApprox(before));
  EXPECT_THROW(servo.step(before, 0.0), InputError);
  EXPECT_THROW(LinearServo(kKin, start_q(), 0.0), InputError);
  // A joint speed cap: a 10 mm step in one 2 ms cycle is 5 m/s, far beyond 0.5 rad/s of any joint.
  LinearServo capped(kKin, start_q(), 10.0, kServoMaxRotSpeedRadS, 0.5);
  try {
    capped.step(isometry_from_ur_pose({0.01, -0.40, 0.45, M_PI, 0, 0}), 0.002);
    FAIL();
  } catch (const GeometryError& e) {
    EXPECT_NE(std::string(e.what()).find("rad/s > 0.50 rad/s"), std::string::npos) << e.what();
  }
}
