// The picking cell's safety against the arm link (issue 15): a hung cell loop
// lets the robot's watchdog stop the arm (the progress lease), and an operator
// stop reaches the safe state (arm stop requested, valve vented) promptly, also
// while the arm link is down and reconnecting.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <mutex>
#include <thread>

#include "picking_rig.hpp"
#include "support/log_capture.hpp"

namespace softpick {
namespace {

using Clock = std::chrono::steady_clock;
using testing::sim_config;

/// The simulated camera, except that a grab can hang (a stuck frame grabber
/// that ignores its timeout) until released.
class HangingCamera final : public Camera {
 public:
  explicit HangingCamera(Camera& inner) : inner_(inner) {}
  ~HangingCamera() override { release(); }
  std::atomic<bool> hang{false};
  std::atomic<bool> hanging{false};
  void release() {
    std::lock_guard lock(mutex_);
    hang = false;
    cv_.notify_all();
  }
  std::optional<Frame> grab(double timeout_s) override {
    if (hang) {
      hanging = true;
      std::unique_lock lock(mutex_);
      cv_.wait_for(lock, std::chrono::seconds(30), [&] { return !hang.load(); });
      hanging = false;
    }
    return inner_.grab(timeout_s);
  }
  std::string describe() const override { return "hanging " + inner_.describe(); }
  int width_px() const override { return inner_.width_px(); }
  int height_px() const override { return inner_.height_px(); }

 private:
  Camera& inner_;
  std::mutex mutex_;
  std::condition_variable cv_;
};

/// The simulated valve, noting when it is first vented after `watch` is set.
class WatchedValve final : public Valve {
 public:
  explicit WatchedValve(Valve& inner) : Valve("watched test valve", ValveSafeState::vent), inner_(inner) {}
  ~WatchedValve() override { shut_down(); }
  std::atomic<bool> watch{false};
  std::atomic<Clock::rep> vented_at{0};

 protected:
  void open_device() override {
    if (inner_.lifecycle() == ValveLifecycle::unconfigured) inner_.configure();
    if (inner_.lifecycle() != ValveLifecycle::active) inner_.activate();
  }
  void write_output(bool energised) override {
    if (inner_.lifecycle() != ValveLifecycle::active) inner_.activate();
    inner_.set_open(energised);
    if (!energised && watch && vented_at.load() == 0) vented_at = Clock::now().time_since_epoch().count();
  }
  void close_device() noexcept override { inner_.enter_safe_state(); }

 private:
  Valve& inner_;
};

struct Rig {
  Rig() : config(sim_config("static_table.yaml", 3)), hw(CellHardware::create(config)) {}
  ~Rig() {
    for (auto& t : threads)
      if (t.joinable()) t.join();
  }
  CellConfig config;
  std::unique_ptr<CellHardware> hw;
  std::vector<std::thread> threads;
  sim::SimController& controller() { return hw->simulator()->controller(); }
};

double ms_between(Clock::rep a, Clock::rep b) {
  return std::chrono::duration<double, std::milli>(Clock::duration(b - a)).count();
}

}  // namespace

// A cell loop stuck in a camera grab keeps the arm's supervisor running: before
// the lease, its heartbeat kept the robot's watchdog fed for as long as the loop
// was stuck. Now the heartbeat is withheld and the robot's watchdog trips.
TEST(LinkReliabilityCell, HungCellLoopLetsTheRobotWatchdogStopTheArm) {
  softpick::testing::LogCapture log;
  Rig rig;
  HangingCamera camera(rig.hw->camera());
  PickingCell* cell_ptr = nullptr;
  std::atomic<bool> started{false};
  std::atomic<int> trips_seen{-1};
  PickingCellOptions o;
  auto* controller = &rig.controller();
  o.on_transition = [&](const CellTransition& t) {
    if (t.to != CellState::detect || started.exchange(true)) return;
    camera.hang = true;  // the next grab hangs
    rig.threads.emplace_back([&, controller] {
      // Lease (4 s for config/sim.yaml) + the robot's watchdog (0.5 s), with slack.
      for (int i = 0; i < 1500 && controller->snapshot().watchdog_trips == 0; ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      trips_seen = controller->snapshot().watchdog_trips;
      cell_ptr->request_stop();
      camera.release();
    });
  };
  PickingCell cell(rig.config, rig.hw->arm(), rig.hw->valve(), camera, rig.hw->pose_history(), o);
  cell_ptr = &cell;
  RunLimits limits;
  limits.duration_s = 60;
  const RunSummary s = cell.run(limits);
  ASSERT_TRUE(started.load());
  EXPECT_TRUE(camera.hang.load() == false);
  EXPECT_GE(trips_seen.load(), 1) << "the robot's watchdog never tripped while the cell loop hung";
  EXPECT_TRUE(log.contains("made no progress")) << "the heartbeat was not withheld for the hung loop";
  EXPECT_EQ(s.stop_reason, "operator stop");
}

// A legitimate run (moves, waits for frames, picks) never lapses the lease.
TEST(LinkReliabilityCell, PickingRunNeverLapsesTheLease) {
  softpick::testing::LogCapture log;
  Rig rig;
  PickingCell cell(rig.config, rig.hw->arm(), rig.hw->valve(), rig.hw->camera(), rig.hw->pose_history(), {});
  RunLimits limits;
  limits.picks = 2;
  limits.duration_s = 60;
  const RunSummary s = cell.run(limits);
  EXPECT_FALSE(s.fault) << s.stop_reason;
  EXPECT_EQ(s.picks_attempted, 2);
  // The lease itself never lapsed. (A watchdog trip is not asserted on: on a
  // saturated machine the 0.5 s sim watchdog can trip from scheduling alone.)
  EXPECT_FALSE(log.contains("made no progress"));
  std::printf("[ measured ] watchdog trips during the run: %d\n", rig.controller().snapshot().watchdog_trips);
}

// Safe state (arm stop requested, valve vented), measured to the valve's vent:
// from request_stop() mid-grasp with the link up, and from the fault when the
// link drops mid-grasp (the controller stays silent, so the arm's supervisor
// keeps reconnecting); then the time an operator stop takes to end the run
// while that reconnect is under way.
TEST(LinkReliabilityCell, SafeStateIsReachedPromptly) {
  for (const bool link_down : {false, true}) {
    Rig rig;
    WatchedValve valve(rig.hw->valve());
    PickingCell* cell_ptr = nullptr;
    std::atomic<Clock::rep> fault_at{0}, stop_at{0};
    std::atomic<bool> injected{false};
    auto* controller = &rig.controller();
    PickingCellOptions o;
    o.recover_timeout_s = 30;
    o.on_transition = [&, controller, link_down](const CellTransition& t) {
      if (t.to != CellState::grasp || injected.exchange(true)) return;
      rig.threads.emplace_back([&, controller, link_down] {
        std::this_thread::sleep_for(std::chrono::milliseconds(300));
        valve.watch = true;
        if (link_down) {
          fault_at = Clock::now().time_since_epoch().count();
          controller->stall_for(10.0);  // no states: every reconnect waits for its first one
          controller->drop_connections();
          for (int i = 0; i < 500 && cell_ptr->state_machine().state() != CellState::recover; ++i)
            std::this_thread::sleep_for(std::chrono::milliseconds(10));
          std::this_thread::sleep_for(std::chrono::milliseconds(500));  // a reconnect under way
        }
        stop_at = Clock::now().time_since_epoch().count();
        cell_ptr->request_stop();
      });
    };
    PickingCell cell(rig.config, rig.hw->arm(), valve, rig.hw->camera(), rig.hw->pose_history(), o);
    cell_ptr = &cell;
    RunLimits limits;
    limits.duration_s = 60;
    const RunSummary s = cell.run(limits);
    const auto returned = Clock::now().time_since_epoch().count();
    EXPECT_EQ(s.stop_reason, "operator stop");
    ASSERT_NE(valve.vented_at.load(), 0) << "the valve was never vented";
    const double vent_ms = ms_between(link_down ? fault_at.load() : stop_at.load(), valve.vented_at.load());
    const double end_ms = ms_between(stop_at.load(), returned);
    std::printf("[ measured ] %s: %s -> valve vented %.1f ms; operator stop -> run() returned %.1f ms\n",
                link_down ? "link dropped mid-grasp, reconnecting" : "link up, mid-grasp",
                link_down ? "fault" : "operator stop", vent_ms, end_ms);
    // The cell loop notices a stop or a lost link between its bounded waits
    // (0.1 s motion polls, 20 ms in RECOVER; a lost link is seen within two
    // heartbeats): generous for a loaded machine.
    EXPECT_LT(vent_ms, 1000.0);
    EXPECT_LT(end_ms, 1000.0);
  }
}

}  // namespace softpick
