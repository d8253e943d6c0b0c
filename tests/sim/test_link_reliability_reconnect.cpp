// The arm link while it drops and comes back (issue 15): readers on other
// threads (the pose-history recorder, the cell's recover() polling the state)
// must survive the transport being re-opened under them, must not spin while
// there is no link, and stop() must return at once while a reconnect hangs on a
// controller that does not answer.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <thread>
#include <vector>

#include "softpick/arm/links.hpp"
#include "softpick/arm/pose_history.hpp"
#include "softpick/core/errors.hpp"
#include "softpick/net/socket.hpp"
#include "softpick/sim/sim_controller.hpp"
#include "support/sim_link_rig.hpp"

using namespace softpick;
using softpick::testing::eventually;
using Clock = std::chrono::steady_clock;

namespace {

/// Runs `body` on a thread until destroyed (also when an ASSERT leaves the test early).
class Hammer {
 public:
  template <class F>
  explicit Hammer(F body) : thread_([this, body] {
      while (!stop_.load()) {
        body();
        calls_.fetch_add(1);
      }
    }) {}
  ~Hammer() {
    stop_.store(true);
    thread_.join();
  }
  long calls() const { return calls_.load(); }

 private:
  std::atomic<bool> stop_{false};
  std::atomic<long> calls_{0};
  std::thread thread_;
};

int link_port(const sim::SimController& sim, const std::string& link) {
  return link == "modbus" ? sim.modbus_port() : sim.rtde_port();
}

/// The controller gone and its port taken by a listener that never accepts: a
/// TCP connect still succeeds (the kernel completes it) but no request is ever
/// answered, so every reconnect hangs until its timeout (RTDE: 2 s).
net::TcpListener blackhole_in_place_of(std::unique_ptr<sim::SimController>& sim, const std::string& link) {
  const int port = link_port(*sim, link);
  sim.reset();
  return net::TcpListener::listen("127.0.0.1", static_cast<std::uint16_t>(port));
}

double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

}  // namespace

class LinkReliability : public ::testing::TestWithParam<std::string> {};

// Defect 1: open() replaced and destroyed the transport's client while
// state()/wait_for_next_state() on other threads were reading it.
TEST_P(LinkReliability, StateReadersOnOtherThreadsSurviveRepeatedReconnects) {
  sim::SimController sim;
  auto arm = softpick::testing::make_sim_link_arm(sim, GetParam());
  arm->connect();
  PoseHistory history(2.0);
  {
    PoseHistoryRecorder recorder(arm->reader(), history);  // as the cell runs it
    Hammer poll_state([&] {
      // As recover() polls: state() and lifecycle(), here without its 20 ms pause.
      if (const auto s = arm->state()) {
        EXPECT_TRUE(std::isfinite(s->robot_time_s));
      }
      (void)arm->lifecycle();
      std::this_thread::yield();
    });
    Hammer wait_state([&] { (void)arm->wait_for_next_state(0.005); });
    constexpr int kDrops = 8;
    for (int i = 0; i < kDrops; ++i) {
      const int before = arm->reconnect_count();
      sim.drop_connections();
      ASSERT_TRUE(eventually([&] { return arm->reconnect_count() > before && arm->lifecycle() == Lifecycle::connected; },
                             15.0))
          << "drop " << i << ": " << arm->last_problem();
    }
    EXPECT_GT(poll_state.calls(), 0);
    EXPECT_GT(wait_state.calls(), 0);
  }
  EXPECT_GE(arm->reconnect_count(), 8);
  // Still streaming after all that.
  EXPECT_TRUE(arm->wait_for_next_state(1.0));
  EXPECT_GT(history.size(), 0u);
}

// Defect 1: while the link was down, wait_for_next_state() returned at once, so
// the pose-history recorder spun on it and burnt a core.
TEST_P(LinkReliability, WaitForNextStateWaitsOutItsTimeoutWhileTheLinkIsDown) {
  auto sim = std::make_unique<sim::SimController>();
  auto arm = softpick::testing::make_sim_link_arm(*sim, GetParam());
  arm->connect();
  auto hole = blackhole_in_place_of(sim, GetParam());
  ASSERT_TRUE(eventually([&] { return arm->lifecycle() == Lifecycle::disconnected; }, 5.0));
  long calls = 0;
  const auto t0 = Clock::now();
  while (ms_since(t0) < 1000) {
    EXPECT_FALSE(arm->wait_for_next_state(0.05));
    ++calls;
  }
  const double rate_hz = calls / (ms_since(t0) * 1e-3);
  std::printf("[ measured ] %s: wait_for_next_state(0.05) calls while the link is down: %.0f /s\n",
              GetParam().c_str(), rate_hz);
  // 20/s when each call waits its 50 ms; a reconnect attempt may end one early.
  EXPECT_LT(rate_hz, 200.0);
}

// Defect 2: the supervisor held the arm mutex across open(), so stop() waited
// for a connect to an unreachable controller to time out (seconds).
TEST_P(LinkReliability, StopReturnsWithin50msWhileAReconnectHangs) {
  auto sim = std::make_unique<sim::SimController>();
  auto arm = softpick::testing::make_sim_link_arm(*sim, GetParam());
  arm->connect();
  arm->activate();
  auto hole = blackhole_in_place_of(sim, GetParam());
  ASSERT_TRUE(eventually([&] { return arm->lifecycle() == Lifecycle::disconnected; }, 5.0));
  std::vector<double> stop_ms, lifecycle_ms;
  for (int i = 0; i < 20; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(15));  // spread over the reconnect attempts
    auto t0 = Clock::now();
    arm->stop();
    stop_ms.push_back(ms_since(t0));
    t0 = Clock::now();
    EXPECT_EQ(arm->lifecycle(), Lifecycle::disconnected);
    lifecycle_ms.push_back(ms_since(t0));
  }
  std::sort(stop_ms.begin(), stop_ms.end());
  std::sort(lifecycle_ms.begin(), lifecycle_ms.end());
  std::printf("[ measured ] %s: stop() with the controller unreachable: p50 %.3f ms, max %.3f ms (20 tries); "
              "lifecycle(): p50 %.3f ms, max %.3f ms\n",
              GetParam().c_str(), stop_ms[10], stop_ms.back(), lifecycle_ms[10], lifecycle_ms.back());
  EXPECT_LT(stop_ms.back(), 50.0);
  EXPECT_LT(lifecycle_ms.back(), 50.0);
}

// With the link up but the controller silent (no states, no Modbus answers), a
// stop goes straight to the transport: it may wait for one write, which is
// bounded by the link's send/request timeout. Measured, not hidden.
TEST_P(LinkReliability, StopDuringAStalledLinkIsBoundedByOneWrite) {
  sim::SimController sim;
  auto arm = softpick::testing::make_sim_link_arm(sim, GetParam());
  arm->connect();
  arm->activate();
  sim.stall_for(3.0);
  std::vector<double> stop_ms;
  for (int i = 0; i < 20; ++i) {
    const auto t0 = Clock::now();
    arm->stop();
    stop_ms.push_back(ms_since(t0));
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::sort(stop_ms.begin(), stop_ms.end());
  std::printf("[ measured ] %s: stop() while the controller is stalled: p50 %.3f ms, max %.3f ms (20 tries)\n",
              GetParam().c_str(), stop_ms[10], stop_ms.back());
  // RTDE: 0.5 s send timeout; Modbus: the poller's request and the write, 0.2 s each.
  EXPECT_LT(stop_ms.back(), 1000.0);
}

INSTANTIATE_TEST_SUITE_P(Links, LinkReliability, ::testing::Values("rtde", "modbus"));
