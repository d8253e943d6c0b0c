// The Arm's supervisor against a scripted transport: what stop(), lifecycle()
// and the heartbeat do while the transport blocks (a connect to an unreachable
// controller, a write that does not get through). The real links are exercised
// against the simulated controller in tests/sim/test_link_reliability_*.cpp.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>

#include <fmt/format.h>

#include "softpick/arm/arm.hpp"
#include "softpick/core/errors.hpp"

using namespace softpick;
using Clock = std::chrono::steady_clock;

namespace {

/// A transport whose link can be dropped, whose open() can hang like a connect
/// to a controller that never answers, and whose writes can be held up. Fresh
/// states arrive every millisecond while it is open. Thread-safe.
class ScriptedTransport final : public ArmTransport {
 public:
  struct Shared {
    std::mutex mutex;
    std::condition_variable changed;
    bool open = false;
    bool blackhole = false;       // open() hangs for open_hang_s, then fails
    double open_hang_s = 1.0;
    int opens_in_progress = 0;
    int opens = 0;
    double write_delay_s = 0;     // every write takes this long
    int writes_in_progress = 0;
    std::vector<CommandBlock> written;
    std::string problem;
  };

  explicit ScriptedTransport(std::shared_ptr<Shared> s) : s_(std::move(s)) {}

  void open() override {
    std::unique_lock lock(s_->mutex);
    ++s_->opens_in_progress;
    s_->changed.notify_all();
    if (s_->blackhole) {
      const auto until = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                            std::chrono::duration<double>(s_->open_hang_s));
      s_->changed.wait_until(lock, until, [&] { return !s_->blackhole; });
      --s_->opens_in_progress;
      s_->changed.notify_all();
      throw TimeoutError("scripted: RTDE request_protocol_version request to 192.0.2.1:30004", s_->open_hang_s);
    }
    --s_->opens_in_progress;
    ++s_->opens;
    s_->open = true;
    s_->problem.clear();
    s_->changed.notify_all();
  }
  void close() noexcept override {
    std::lock_guard lock(s_->mutex);
    s_->open = false;
    s_->changed.notify_all();
  }
  bool is_open() const override {
    std::lock_guard lock(s_->mutex);
    return s_->open;
  }
  std::string describe() const override { return "scripted 192.0.2.1:30004"; }
  std::string controller_version() const override { return "5.15.0.0"; }
  std::optional<ArmState> latest() const override {
    std::lock_guard lock(s_->mutex);
    if (!s_->open) return std::nullopt;
    return fresh();
  }
  std::optional<ArmState> wait_for_next(double timeout_s) const override {
    std::unique_lock lock(s_->mutex);
    const double wait_s = s_->open ? std::min(timeout_s, 0.001) : timeout_s;
    s_->changed.wait_for(lock, std::chrono::duration<double>(wait_s));
    if (!s_->open) return std::nullopt;
    return fresh();
  }
  void write(const CommandBlock& block) override {
    std::unique_lock lock(s_->mutex);
    if (!s_->open) throw LinkError("scripted: not connected");
    ++s_->writes_in_progress;
    s_->changed.notify_all();
    if (s_->write_delay_s > 0) {
      // The lock is released meanwhile: a write that does not get through
      // blocks only its caller.
      s_->changed.wait_for(lock, std::chrono::duration<double>(s_->write_delay_s), [] { return false; });
    }
    --s_->writes_in_progress;
    s_->written.push_back(block);
    s_->changed.notify_all();
  }
  void write_target(const CommandBlock& block) override { write(block); }
  std::string problem() const override {
    std::lock_guard lock(s_->mutex);
    return s_->problem;
  }

 private:
  static ArmState fresh() {
    ArmState st;
    st.received = Clock::now();
    st.robot_time_s = std::chrono::duration<double>(st.received.time_since_epoch()).count();
    st.robot_mode = 7;
    st.safety_mode = 1;
    st.contract_version = regs::kContractVersion;
    st.program_state = regs::ProgramState::idle;
    return st;
  }
  std::shared_ptr<Shared> s_;
};

ArmOptions scripted_options() {
  ArmOptions o;
  o.limits.workspace_min_m = {-1.5, -1.5, -0.5};
  o.limits.workspace_max_m = {1.5, 1.5, 1.5};
  o.heartbeat_period_s = 0.02;
  o.reconnect_backoff_initial_s = 0.01;
  o.reconnect_backoff_max_s = 0.05;
  return o;
}

template <class Pred>
bool eventually(Pred pred, double timeout_s) {
  const auto deadline = Clock::now() + std::chrono::duration<double>(timeout_s);
  while (Clock::now() < deadline) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return pred();
}

double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

struct Latency {
  double p50_ms = 0, max_ms = 0;
};
Latency summarise(std::vector<double> ms) {
  std::sort(ms.begin(), ms.end());
  return {ms[ms.size() / 2], ms.back()};
}

/// The link dropped, and the supervisor's reconnect hanging in open().
void drop_into_a_hanging_reconnect(ScriptedTransport::Shared& s, Arm& arm) {
  {
    std::lock_guard lock(s.mutex);
    s.blackhole = true;
    s.open_hang_s = 3.0;  // much longer than the measurements: every one falls inside it
    s.open = false;
    s.problem = "scripted drop";
    s.changed.notify_all();
  }
  ASSERT_TRUE(eventually([&] { return arm.lifecycle() == Lifecycle::disconnected; }, 5.0));
  ASSERT_TRUE(eventually(
      [&] {
        std::lock_guard lock(s.mutex);
        return s.opens_in_progress > 0;
      },
      5.0));
}

void end_blackhole(ScriptedTransport::Shared& s) {
  std::lock_guard lock(s.mutex);
  s.blackhole = false;
  s.changed.notify_all();
}

}  // namespace

// Issue 15, defect 2: the supervisor held the arm mutex across open(), so stop()
// (called by the safe state before venting) and lifecycle() waited out a whole
// connect attempt (seconds) toward an unreachable controller.
TEST(ArmSupervisor, StopAndLifecycleReturnPromptlyWhileAReconnectHangs) {
  auto s = std::make_shared<ScriptedTransport::Shared>();
  Arm arm(std::make_unique<ScriptedTransport>(s), nullptr, scripted_options());
  arm.connect();
  arm.activate();
  drop_into_a_hanging_reconnect(*s, arm);

  std::vector<double> stop_ms, lifecycle_ms;
  for (int i = 0; i < 20; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    auto t0 = Clock::now();
    EXPECT_EQ(arm.lifecycle(), Lifecycle::disconnected);
    lifecycle_ms.push_back(ms_since(t0));
    t0 = Clock::now();
    arm.stop();
    stop_ms.push_back(ms_since(t0));
  }
  {
    std::lock_guard lock(s->mutex);
    EXPECT_GT(s->opens_in_progress, 0) << "the measurements must fall inside the hanging connect";
  }
  const Latency stop = summarise(stop_ms), life = summarise(lifecycle_ms);
  std::printf("[ measured ] stop() during a hanging reconnect: p50 %.3f ms, max %.3f ms (20 tries)\n", stop.p50_ms,
              stop.max_ms);
  std::printf("[ measured ] lifecycle() during a hanging reconnect: p50 %.3f ms, max %.3f ms\n", life.p50_ms,
              life.max_ms);
  EXPECT_LT(stop.max_ms, 50.0);
  EXPECT_LT(life.max_ms, 50.0);
  end_blackhole(*s);
}

// A stop requested while the link is down is not lost: the first block written
// on the new link carries it (the robot's watchdog has stopped the arm by then
// anyway; this keeps a program that survived the outage from resuming).
TEST(ArmSupervisor, StopRequestedWhileTheLinkIsDownIsSentOnReconnect) {
  auto s = std::make_shared<ScriptedTransport::Shared>();
  Arm arm(std::make_unique<ScriptedTransport>(s), nullptr, scripted_options());
  arm.connect();
  arm.activate();
  drop_into_a_hanging_reconnect(*s, arm);
  std::size_t written_before = 0;
  {
    std::lock_guard lock(s->mutex);
    written_before = s->written.size();
  }
  arm.stop();
  end_blackhole(*s);
  ASSERT_TRUE(eventually([&] { return arm.lifecycle() == Lifecycle::connected; }, 5.0)) << arm.last_problem();
  std::lock_guard lock(s->mutex);
  ASSERT_GT(s->written.size(), written_before);
  EXPECT_EQ(s->written[written_before].code, regs::CommandCode::stop);
}

// A write that does not get through (the controller's receive window full)
// holds up only the thread that is writing: stop() returns at once and the stop
// goes out right after the write in flight.
TEST(ArmSupervisor, StopDoesNotWaitBehindAWriteInFlight) {
  auto s = std::make_shared<ScriptedTransport::Shared>();
  Arm arm(std::make_unique<ScriptedTransport>(s), nullptr, scripted_options());
  arm.connect();
  arm.activate();
  {
    std::lock_guard lock(s->mutex);
    s->write_delay_s = 0.3;
  }
  ASSERT_TRUE(eventually(
      [&] {
        std::lock_guard lock(s->mutex);
        return s->writes_in_progress > 0;
      },
      5.0));
  const auto t0 = Clock::now();
  arm.stop();
  const double stop_ms = ms_since(t0);
  const auto t1 = Clock::now();
  EXPECT_EQ(arm.lifecycle(), Lifecycle::active);
  const double lifecycle_ms = ms_since(t1);
  std::printf("[ measured ] stop() during a 300 ms write: %.3f ms; lifecycle(): %.3f ms\n", stop_ms, lifecycle_ms);
  EXPECT_LT(stop_ms, 50.0);
  EXPECT_LT(lifecycle_ms, 50.0);
  {
    std::lock_guard lock(s->mutex);
    s->write_delay_s = 0;
  }
  EXPECT_TRUE(eventually(
      [&] {
        std::lock_guard lock(s->mutex);
        return std::any_of(s->written.begin(), s->written.end(),
                           [](const CommandBlock& b) { return b.code == regs::CommandCode::stop; });
      },
      5.0));
}

static int last_heartbeat(ScriptedTransport::Shared& s) {
  std::lock_guard lock(s.mutex);
  return s.written.empty() ? -1 : s.written.back().heartbeat;
}

// Issue 15, defect 5: with the lease required, the heartbeat goes on only while
// progress is reported, and comes back with it.
TEST(ArmProgressLease, HeartbeatIsWithheldWhileNoProgressIsReported) {
  auto s = std::make_shared<ScriptedTransport::Shared>();
  Arm arm(std::make_unique<ScriptedTransport>(s), nullptr, scripted_options());
  arm.connect();
  arm.activate();
  arm.require_progress(0.2);
  const int h0 = last_heartbeat(*s);
  const auto t0 = Clock::now();
  while (ms_since(t0) < 400) {
    arm.report_progress();
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_GT(last_heartbeat(*s), h0 + 3) << "progress reported: the heartbeat goes on";
  // No progress: after the 0.2 s lease (and slack for a loaded machine) it stops.
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  const int h1 = last_heartbeat(*s);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_EQ(last_heartbeat(*s), h1) << "no progress: the heartbeat must stand still";
  // Progress again: it resumes.
  arm.report_progress();
  EXPECT_TRUE(eventually(
      [&] {
        arm.report_progress();
        return last_heartbeat(*s) > h1;
      },
      5.0));
  // Released: no progress needed.
  arm.release_progress();
  const int h2 = last_heartbeat(*s);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  EXPECT_GT(last_heartbeat(*s), h2);
}

TEST(ArmProgressLease, RequiresAPositiveWindow) {
  auto s = std::make_shared<ScriptedTransport::Shared>();
  Arm arm(std::make_unique<ScriptedTransport>(s), nullptr, scripted_options());
  EXPECT_THROW(arm.require_progress(0.0), InputError);
  EXPECT_THROW(arm.require_progress(std::nan("")), InputError);
}
