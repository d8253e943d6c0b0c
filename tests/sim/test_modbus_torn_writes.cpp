// Issue 15, defect 3: a Modbus command block read while the PC writes it.
//
// The simulated server stores each write request one word at a time with a
// pause between words (SimController::tear_modbus_writes), so the simulated
// program can read a block half old and half new, as a controller whose Modbus
// server and program threads interleave can. The old hi-lo-hi int32 check let
// such reads through: a coordinate crossing a multiple of 65 536 µm read the new
// high word with the old low word, 65.5 mm off. The generation counter
// (regs::kMbGeneration) makes the program take only whole blocks.
//
// Ground truth is every control step of the simulator (the step callback): the
// target the program tracked, and where the flange went.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <mutex>
#include <thread>

#include "softpick/arm/links.hpp"
#include "softpick/sim/sim_controller.hpp"
#include "support/sim_link_rig.hpp"

using namespace softpick;

namespace {

const UrPose kStart{0.0, -0.40, 0.45, M_PI, 0.0, 0.0};  // the sim's initial flange pose
constexpr auto kWordGap = std::chrono::microseconds(150);  // 21 words: a block takes ~3 ms, > one 2 ms step

std::unique_ptr<Arm> make_modbus_arm(sim::SimController& sim) {
  auto arm = softpick::testing::make_sim_link_arm(sim, "modbus");
  arm->connect();
  arm->activate();
  return arm;
}

UrPose at_x(double x_m) {
  UrPose p = kStart;
  p[0] = x_m;
  return p;
}

}  // namespace

// A servo target crossing x = 0 and x = 65.536 mm (both multiples of 65 536 µm)
// at belt speed, every write torn word by word: the tracked target never leaves
// the belt's line, and the flange never jumps.
TEST(ModbusTornWrites, AServoTargetCrossingAWordBoundaryIsNeverReadTorn) {
  sim::SimController sim;
  auto arm = make_modbus_arm(sim);
  sim.tear_modbus_writes(kWordGap);
  const double v_m_s = 0.1, x0_m = -0.02;
  const double t0 = sim.robot_time_s();
  auto belt_x = [&](double t) { return x0_m + v_m_s * (t - t0); };

  std::mutex mu;
  double worst_target_off_m = 0, worst_y_off_m = 0, min_x = 1e9, max_x = -1e9;
  int steps = 0;
  sim.set_step_callback([&](const sim::SimArmSnapshot& s) {
    if (!s.servo_target) return;
    const auto p = s.servo_target->translation();
    std::lock_guard lock(mu);
    // The PC writes the target for its own instant; under load it can lag by
    // some tens of ms (a few mm at 0.1 m/s). A torn read is 65.5 mm off.
    worst_target_off_m = std::max(worst_target_off_m, std::abs(p.x() - belt_x(s.robot_time_s)));
    worst_y_off_m = std::max(worst_y_off_m, std::abs(p.y() - kStart[1]) + std::abs(p.z() - kStart[2]));
    min_x = std::min(min_x, p.x());
    max_x = std::max(max_x, p.x());
    ++steps;
  });

  MotionCommand c;
  c.code = regs::CommandCode::servo_linear;
  c.target = at_x(belt_x(t0));
  c.speed = 1.0;
  c.acceleration = 1.0;
  const std::int32_t seq = arm->send(c);
  while (sim.robot_time_s() - t0 < 1.0) {
    arm->update_servo_target(seq, at_x(belt_x(sim.robot_time_s())));
    std::this_thread::sleep_for(std::chrono::milliseconds(4));
  }
  arm->stop();
  sim.set_step_callback(nullptr);

  std::lock_guard lock(mu);
  ASSERT_GT(steps, 200) << "the servo barely ran";
  EXPECT_LT(min_x, -0.005) << "the target never crossed x = 0";
  EXPECT_GT(max_x, 0.0656) << "the target never crossed x = 65.536 mm";
  EXPECT_LT(worst_target_off_m, 0.02) << "a tracked target left the belt's line (a torn read is 65.5 mm off)";
  EXPECT_LT(worst_y_off_m, 1e-5);
}

// Discrete moves, each block torn word by word (the code and sequence land before
// the pose): the program starts each move only on its whole block, so the arm
// ends where it was sent every time, never at the previous target or a mix.
TEST(ModbusTornWrites, AMoveIsStartedOnlyOnItsWholeBlock) {
  sim::SimController sim;
  auto arm = make_modbus_arm(sim);
  sim.tear_modbus_writes(kWordGap);
  const std::array<double, 4> xs_m{0.030, -0.030, 0.0660, -0.0010};  // across 0 and 65.536 mm
  for (double x : xs_m) {
    const auto seq = arm->send(softpick::testing::movel(at_x(x)));
    arm->wait_until_done(seq, 5.0);
    const auto end = sim.snapshot().flange.translation();
    EXPECT_NEAR(end.x(), x, 1e-4) << "sent to x = " << x;
    EXPECT_NEAR(end.y(), kStart[1], 1e-4);
    EXPECT_NEAR(end.z(), kStart[2], 1e-4);
  }
}
