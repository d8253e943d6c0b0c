// The progress lease (issue 15, defect 5) against the simulated controller's
// robot program: a control loop that stops reporting progress lets the robot's
// watchdog stop the arm, while a long legitimate wait does not.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <thread>

#include "softpick/arm/links.hpp"
#include "softpick/core/errors.hpp"
#include "softpick/sim/sim_controller.hpp"
#include "support/sim_link_rig.hpp"

using namespace softpick;
using softpick::testing::eventually;
using softpick::testing::movel;
using ::testing::HasSubstr;

namespace {

/// `dx_m` along base x from where the arm is now, tool pointing down. (Not the
/// reported orientation: Modbus rounds it to 1 mrad, which can land above π.)
UrPose offset_from_current(Arm& arm, double dx_m) {
  const auto s = arm.wait_for_next_state(1.0);
  if (!s) throw LinkError("test: no arm state");
  return {s->tcp_pose[0] + dx_m, s->tcp_pose[1], s->tcp_pose[2], M_PI, 0.0, 0.0};
}

}  // namespace

class ArmProgressLeaseLink : public ::testing::TestWithParam<std::string> {};

// A cell loop that hangs (here: stops calling anything) must let the robot-side
// watchdog trip; before, the supervisor kept feeding it whatever the loop did.
TEST_P(ArmProgressLeaseLink, NoProgressLetsTheRobotWatchdogStopTheArm) {
  sim::SimController sim;
  auto arm = softpick::testing::make_sim_link_arm(sim, GetParam());
  arm->connect();
  arm->activate();
  arm->require_progress(0.5);
  // Slow and long (several seconds): still moving when the watchdog trips.
  const auto seq = arm->send(movel(offset_from_current(*arm, 0.25), 0.05, 0.5));
  ASSERT_TRUE(eventually([&] { return sim.snapshot().moving; }, 2.0));
  // While the loop reports progress the arm keeps going.
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < std::chrono::milliseconds(1200)) {
    arm->report_progress();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_EQ(sim.snapshot().watchdog_trips, 0);
  EXPECT_TRUE(sim.snapshot().moving);
  // The loop hangs: no more progress. Lease 0.5 s + watchdog 0.5 s, with slack.
  ASSERT_TRUE(eventually([&] { return sim.snapshot().watchdog_trips == 1; }, 5.0));
  EXPECT_TRUE(eventually([&] { return !sim.snapshot().moving; }, 2.0));
  EXPECT_EQ(sim.snapshot().program_state, static_cast<int>(regs::ProgramState::watchdog));
  // The link itself is fine: only the heartbeat was withheld.
  EXPECT_EQ(arm->lifecycle(), Lifecycle::active);
  // The loop comes back: it learns what happened.
  try {
    arm->wait_until_done(seq, 2.0);
    FAIL() << "the command cannot complete after a watchdog stop";
  } catch (const LinkError& e) {
    EXPECT_THAT(e.what(), HasSubstr("watchdog"));
  }
  EXPECT_EQ(sim.snapshot().watchdog_trips, 1);
}

// A move that takes much longer than the lease, waited for with
// wait_until_done(), is progress: the watchdog must not trip.
TEST_P(ArmProgressLeaseLink, LongWaitUntilDoneDoesNotLapseTheLease) {
  sim::SimController sim;
  auto arm = softpick::testing::make_sim_link_arm(sim, GetParam());
  arm->connect();
  arm->activate();
  arm->require_progress(0.3);
  const UrPose target = offset_from_current(*arm, 0.15);
  const auto t0 = std::chrono::steady_clock::now();
  arm->wait_until_done(arm->send(movel(target, 0.1, 0.5)), 10.0);  // ~1.7 s
  const double took_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_GT(took_s, 1.0) << "the move must outlast the 0.3 s lease for this test to mean anything";
  EXPECT_EQ(sim.snapshot().watchdog_trips, 0);
  EXPECT_LT(softpick::testing::position_error_m(sim.snapshot().flange, target), 1e-6);
}

// Off by default: an Arm used directly (calibration tools) keeps its heartbeat
// without ever reporting progress.
TEST_P(ArmProgressLeaseLink, OffByDefault) {
  sim::SimController sim;
  auto arm = softpick::testing::make_sim_link_arm(sim, GetParam());
  arm->connect();
  arm->activate();
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // 3 watchdog periods
  EXPECT_EQ(sim.snapshot().watchdog_trips, 0);
  // And released: the same.
  arm->require_progress(0.2);
  arm->release_progress();
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  EXPECT_EQ(sim.snapshot().watchdog_trips, 0);
}

INSTANTIATE_TEST_SUITE_P(Links, ArmProgressLeaseLink, ::testing::Values("rtde", "modbus"));
