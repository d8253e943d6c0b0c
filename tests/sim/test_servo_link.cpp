// servo_linear end to end: softpick's Arm streams a moving target
// (update_servo_target) to the simulated controller over RTDE and over Modbus.
// Ground truth is the simulator's snapshot: the true flange pose and the target
// the program tracked in that cycle.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <thread>

#include "softpick/arm/links.hpp"
#include "softpick/core/errors.hpp"
#include "softpick/sim/sim_controller.hpp"
#include "support/temp_dir.hpp"

using ::testing::HasSubstr;
using namespace softpick;

namespace {

const std::filesystem::path kScript = softpick::testing::source_dir() / "firmware" / "softpick.script";
const UrPose kStart{0.0, -0.40, 0.45, M_PI, 0.0, 0.0};  // the sim's initial flange pose

ArmOptions test_options() {
  ArmOptions o;
  o.limits.workspace_min_m = {-1.5, -1.5, -0.5};
  o.limits.workspace_max_m = {1.5, 1.5, 1.5};
  o.limits.max_speed_m_s = 1.0;
  o.limits.max_acceleration_m_s2 = 4.0;
  o.heartbeat_period_s = 0.05;
  o.watchdog_timeout_s = 0.5;
  o.reconnect_backoff_initial_s = 0.05;
  return o;
}

std::unique_ptr<ArmTransport> make_transport(sim::SimController& sim, const std::string& link) {
  const LinkEndpoint ep{sim.host(), link == "modbus" ? sim.modbus_port() : sim.rtde_port(), link == "modbus" ? 0.2 : 2.0};
  return link == "modbus" ? make_modbus_transport(ep, 0.01) : make_rtde_transport(ep, 500);
}

std::unique_ptr<Arm> make_active_arm(sim::SimController& sim, const std::string& link) {
  auto opt = test_options();
  auto loader = make_script_loader(kScript, sim.host(), sim.script_port(), link, opt.watchdog_timeout_s, 2.0);
  auto arm = std::make_unique<Arm>(make_transport(sim, link), loader, opt);
  arm->connect();
  arm->activate();
  return arm;
}

MotionCommand servo(const UrPose& target, double v) {
  MotionCommand c;
  c.code = regs::CommandCode::servo_linear;
  c.target = target;
  c.speed = v;
  c.acceleration = 1.0;
  return c;
}

UrPose shifted(UrPose p, double dx_m, double dy_m = 0, double dz_m = 0) {
  p[0] += dx_m;
  p[1] += dy_m;
  p[2] += dz_m;
  return p;
}

double distance_m(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.translation() - b.translation()).norm();
}

template <class Pred>
bool eventually(Pred pred, double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < deadline) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return pred();
}

}  // namespace

class ServoLinkTest : public ::testing::TestWithParam<std::tuple<std::string, double>> {};

// A belt target at v: after the catch-up the arm sits on the tracked target
// (< 1 mm) and moves with the belt.
TEST_P(ServoLinkTest, FollowsATargetMovingAtBeltSpeed) {
  const auto [link, belt_m_s] = GetParam();
  sim::SimController sim;
  auto arm = make_active_arm(sim, link);
  const double t0 = sim.robot_time_s();
  const double x0 = -0.03;  // the target starts 30 mm behind the arm
  auto belt_at = [&](double t) { return shifted(kStart, x0 + belt_m_s * (t - t0)); };
  const std::int32_t seq = arm->send(servo(belt_at(t0), 1.0));
  // send() returns once the block is on its way; the controller takes it on its
  // next 2 ms cycle, later on a loaded machine. Only a servo that has started can
  // end early (the assertion in the loop): this was the "ended at t = 0 s" flake.
  ASSERT_TRUE(eventually([&] { return sim.snapshot().servo_target.has_value(); }, 1.0)) << "the servo never started";
  const double settle_s = 0.5, run_s = 1.5;
  int checked = 0;
  std::vector<double> errors_m;
  double worst_lag_m = 0;
  for (;;) {
    const double t = sim.robot_time_s();
    if (t - t0 > run_s) break;
    arm->update_servo_target(seq, belt_at(t));
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    const auto snap = sim.snapshot();
    ASSERT_TRUE(snap.servo_target) << "servo ended at t = " << snap.robot_time_s - t0 << " s";
    EXPECT_EQ(snap.program_state, static_cast<int>(regs::ProgramState::moving));
    if (snap.robot_time_s - t0 < settle_s) continue;
    errors_m.push_back(distance_m(snap.flange, *snap.servo_target));
    // Against the belt itself the arm lags by the link latency only (generous for a loaded machine).
    worst_lag_m = std::max(worst_lag_m, distance_m(snap.flange, isometry_from_ur_pose(belt_at(snap.robot_time_s))));
    ++checked;
  }
  EXPECT_GT(checked, 20);
  // A sample right after a late PC update (a loaded machine) may still be closing
  // a jump of several mm, now under the servo's acceleration bound (no jerk that
  // would shake a held fruit loose), so the tail is longer at 0.3 m/s (p90
  // measured 1.03–1.08 mm); the settled servo sits on its target.
  std::sort(errors_m.begin(), errors_m.end());
  EXPECT_LT(errors_m[errors_m.size() / 2], 1e-3);
  EXPECT_LT(errors_m[errors_m.size() * 9 / 10], 2e-3);
  EXPECT_LT(worst_lag_m, belt_m_s * 0.15 + 1e-3);
  // It moved with the belt: the true flange is about where the belt is.
  const auto end = sim.snapshot();
  EXPECT_NEAR(end.flange.translation().x(), belt_at(end.robot_time_s)[0], belt_m_s * 0.15 + 1e-3);
  EXPECT_NEAR(end.flange.translation().y(), kStart[1], 1e-6);
  // Still tracking: servo_linear never finishes by itself.
  EXPECT_TRUE(end.moving);
  arm->stop();
  ASSERT_TRUE(eventually([&] { return !sim.snapshot().moving; }, 3.0));
}

// A target 0.2 m away at 0.1 m/s: the true flange never moves faster than 0.1 m/s.
TEST_P(ServoLinkTest, RespectsTheSpeedLimit) {
  const auto [link, speed_m_s] = GetParam();
  sim::SimController sim;
  auto arm = make_active_arm(sim, link);
  const UrPose far = shifted(kStart, 0.10, -0.05, -0.10);
  const std::int32_t seq = arm->send(servo(kStart, speed_m_s));
  ASSERT_TRUE(eventually([&] { return sim.snapshot().servo_target.has_value(); }, 2.0));
  arm->update_servo_target(seq, far);
  const double t0 = sim.robot_time_s();
  const double travel_s = 0.15 / speed_m_s;
  auto prev = sim.snapshot();
  double fastest_m_s = 0;
  while (sim.robot_time_s() - t0 < travel_s * 0.6) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    const auto s = sim.snapshot();
    fastest_m_s = std::max(fastest_m_s, s.linear_velocity_m_s.norm());
    if (s.robot_time_s > prev.robot_time_s) {
      EXPECT_LE(distance_m(s.flange, prev.flange) / (s.robot_time_s - prev.robot_time_s), speed_m_s * (1 + 1e-6));
    }
    prev = s;
  }
  EXPECT_NEAR(fastest_m_s, speed_m_s, speed_m_s * 1e-6);  // at the limit, not beyond
  EXPECT_GT(distance_m(sim.snapshot().flange, isometry_from_ur_pose(far)), 0.01);  // not there yet
  // ... and it gets there.
  ASSERT_TRUE(eventually([&] { return distance_m(sim.snapshot().flange, isometry_from_ur_pose(far)) < 1e-9; },
                         travel_s * 2 + 3.0));
}

INSTANTIATE_TEST_SUITE_P(Links, ServoLinkTest,
                         ::testing::Combine(::testing::Values("rtde", "modbus"), ::testing::Values(0.1, 0.3)));

class ServoLinkErrors : public ::testing::TestWithParam<std::string> {};

TEST_P(ServoLinkErrors, UnreachableTargetEndsTheServoWithUnreachable) {
  sim::SimController sim;
  auto arm = make_active_arm(sim, GetParam());
  // Already the first target out of reach (UR5e: 0.85 m): refused at once.
  try {
    arm->wait_until_done(arm->send(servo({1.3, 0.0, 0.3, M_PI, 0, 0}, 0.5)), 3.0);
    FAIL();
  } catch (const CommandRejected& e) {
    EXPECT_THAT(e.what(), HasSubstr("unreachable"));
  }
  // Tracking toward a target that leaves the reach: stops where the reach ends.
  const std::int32_t seq = arm->send(servo(kStart, 0.5));
  ASSERT_TRUE(eventually([&] { return sim.snapshot().servo_target.has_value(); }, 2.0));
  arm->update_servo_target(seq, {1.3, -0.40, 0.45, M_PI, 0, 0});
  try {
    arm->wait_until_done(seq, 5.0);
    FAIL();
  } catch (const CommandRejected& e) {
    EXPECT_THAT(e.what(), HasSubstr("unreachable"));
  }
  ASSERT_TRUE(eventually([&] { return !sim.snapshot().moving; }, 3.0));
  const auto snap = sim.snapshot();
  EXPECT_EQ(snap.program_state, static_cast<int>(regs::ProgramState::error));
  EXPECT_GT(snap.flange.translation().x(), 0.3);  // it did track toward it
  EXPECT_LT(snap.flange.translation().x(), 1.0);
  // A further update of the failed servo is refused.
  EXPECT_THROW(arm->update_servo_target(seq, kStart), CommandRejected);
  // A non-finite target never leaves the PC.
  const std::int32_t seq2 = arm->send(servo(kStart, 0.5));
  UrPose nan = kStart;
  nan[0] = std::numeric_limits<double>::quiet_NaN();
  try {
    arm->update_servo_target(seq2, nan);
    FAIL();
  } catch (const CommandRejected& e) {
    EXPECT_THAT(e.what(), HasSubstr("not finite"));
  }
}

TEST_P(ServoLinkErrors, UpdateForAnotherCommandIsRejected) {
  sim::SimController sim;
  auto arm = make_active_arm(sim, GetParam());
  const std::int32_t seq = arm->send(servo(kStart, 0.2));
  try {
    arm->update_servo_target(seq + 1, shifted(kStart, 0.01));
    FAIL();
  } catch (const CommandRejected& e) {
    EXPECT_THAT(e.what(), HasSubstr(std::to_string(seq + 1)));
  }
  // A movel is not a servo, even as the latest command.
  MotionCommand m = servo(shifted(kStart, 0.02), 0.2);
  m.code = regs::CommandCode::move_linear;
  const std::int32_t move = arm->send(m);
  EXPECT_THROW(arm->update_servo_target(move, shifted(kStart, 0.03)), CommandRejected);
  EXPECT_THROW(arm->update_servo_target(seq, shifted(kStart, 0.03)), CommandRejected);  // superseded
  arm->wait_until_done(move, 5.0);
  EXPECT_LT(distance_m(sim.snapshot().flange, isometry_from_ur_pose(m.target)), 1e-6);  // the updates went nowhere
  arm->deactivate();
  EXPECT_THROW(arm->update_servo_target(move, kStart), CommandRejected);
}

// Driven through the transport so the heartbeat can be withheld: the servo is
// braked to rest and the program reports the watchdog.
TEST_P(ServoLinkErrors, HeartbeatLapseStopsTheServo) {
  sim::SimController sim;
  auto t = make_transport(sim, GetParam());
  t->open();
  make_script_loader(kScript, sim.host(), sim.script_port(), GetParam(), 0.1, 2.0)();
  ASSERT_TRUE(eventually([&] { return sim.snapshot().program_running; }, 2.0));
  CommandBlock b;
  b.watchdog_timeout_ms = 100;
  b.heartbeat = 1;
  t->write(b);
  b.code = regs::CommandCode::servo_linear;
  b.sequence = 1;
  b.target = kStart;
  b.speed = 0.05;
  b.acceleration = 1.0;
  t->write(b);
  ASSERT_TRUE(eventually([&] { return sim.snapshot().servo_target.has_value(); }, 1.0));
  b.target = shifted(kStart, 0.3);  // six seconds away at 0.05 m/s
  t->write_target(b);
  ASSERT_TRUE(eventually([&] { return sim.snapshot().linear_velocity_m_s.norm() > 0.04; }, 1.0));
  // No more heartbeats: within the 100 ms watchdog (+ braking) the arm must stop.
  ASSERT_TRUE(eventually([&] { return !sim.snapshot().moving; }, 2.0));
  const auto snap = sim.snapshot();
  EXPECT_EQ(snap.watchdog_trips, 1);
  EXPECT_EQ(snap.program_state, static_cast<int>(regs::ProgramState::watchdog));
  EXPECT_FALSE(snap.servo_target);
  EXPECT_GT(distance_m(snap.flange, isometry_from_ur_pose(b.target)), 0.2);
  EXPECT_LT(snap.linear_velocity_m_s.norm(), 1e-9);
  t->close();
}

INSTANTIATE_TEST_SUITE_P(Links, ServoLinkErrors, ::testing::Values("rtde", "modbus"));
