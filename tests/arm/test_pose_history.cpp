// PoseHistory against synthetic pose streams whose pose is known in closed form
// at every instant (linear motion + constant-rate rotation about z), and the
// clock mapping against a known offset hidden under random link latency.
#include "softpick/arm/pose_history.hpp"

#include <gtest/gtest.h>

#include <condition_variable>
#include <deque>
#include <random>

#include "softpick/core/errors.hpp"

namespace softpick {
namespace {

using Clock = std::chrono::steady_clock;

// Ground truth: x = 0.3 + 0.2 t, y = −0.1 + 0.05 t, z = 0.4; rotation about z
// at 0.5 rad/s starting at 0.2 rad, on top of a fixed tilt (tool pointing down).
Eigen::Isometry3d truth_at(double t_s) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(0.3 + 0.2 * t_s, -0.1 + 0.05 * t_s, 0.4);
  T.linear() = (Eigen::AngleAxisd(0.2 + 0.5 * t_s, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(3.0, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  return T;
}

ArmState state_at(double t_s, Clock::time_point received = Clock::time_point{}) {
  ArmState s;
  s.robot_time_s = t_s;
  s.received = received;
  s.tcp_pose = ur_pose_from_isometry(truth_at(t_s));
  return s;
}

void expect_pose_near(const Eigen::Isometry3d& got, const Eigen::Isometry3d& want, double tol) {
  EXPECT_LT((got.translation() - want.translation()).norm(), tol);
  EXPECT_LT(rotation_angle_between_rad(got.rotation(), want.rotation()), tol);
}

TEST(PoseHistory, InterpolationIsExactForLinearMotionAndRotationAboutZ) {
  PoseHistory h(5.0);
  for (int i = 0; i <= 250; ++i) h.record(state_at(1.0 + i * 0.008));  // 125 Hz for 2 s
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> t(1.0, 3.0);
  for (int i = 0; i < 500; ++i) {
    const double ts = t(rng);
    const auto p = h.pose_at(ts);
    ASSERT_TRUE(p) << ts;
    expect_pose_near(*p, truth_at(ts), 1e-9);
  }
  // Exactly on a sample and at both ends.
  expect_pose_near(*h.pose_at(1.0), truth_at(1.0), 1e-12);
  expect_pose_near(*h.pose_at(3.0), truth_at(3.0), 1e-12);
  expect_pose_near(*h.pose_at(1.0 + 17 * 0.008), truth_at(1.0 + 17 * 0.008), 1e-12);
}

TEST(PoseHistory, MidpointIsHalfwayEvenForSparseSamples) {
  // Two samples 1 s apart: halfway must be half the rotation (slerp), not a
  // renormalised matrix average.
  PoseHistory h(5.0);
  h.record(state_at(0.0));
  h.record(state_at(1.0));
  expect_pose_near(*h.pose_at(0.5), truth_at(0.5), 1e-9);
  expect_pose_near(*h.pose_at(0.25), truth_at(0.25), 1e-9);
}

TEST(PoseHistory, NulloptOutsideTheKeptStates) {
  PoseHistory h(5.0);
  EXPECT_FALSE(h.pose_at(0.0));
  EXPECT_FALSE(h.newest());
  EXPECT_FALSE(h.robot_time_of(Clock::now()));
  for (int i = 0; i <= 10; ++i) h.record(state_at(2.0 + i * 0.01));
  EXPECT_FALSE(h.pose_at(1.999));
  EXPECT_FALSE(h.pose_at(2.2, 0.01));
  EXPECT_FALSE(h.pose_at(std::nan("")));
  EXPECT_TRUE(h.pose_at(2.0));
  EXPECT_TRUE(h.pose_at(2.1));
}

TEST(PoseHistory, ExtrapolatesAtConstantVelocityUpToTheLimit) {
  PoseHistory h(5.0);
  for (int i = 0; i <= 10; ++i) h.record(state_at(i * 0.008));
  const double newest = 10 * 0.008;
  const auto p = h.pose_at(newest + 0.005, 0.01);
  ASSERT_TRUE(p);
  expect_pose_near(*p, truth_at(newest + 0.005), 1e-9);  // the truth is constant velocity
  EXPECT_TRUE(h.pose_at(newest + 0.0099, 0.01));
  EXPECT_FALSE(h.pose_at(newest + 0.0101, 0.01));
  EXPECT_TRUE(h.pose_at(newest + 0.05, 0.1));
  EXPECT_FALSE(h.pose_at(newest + 0.001, 0.0));
}

TEST(PoseHistory, SingleStateIsHeldWithinTheLimit) {
  PoseHistory h(5.0);
  h.record(state_at(1.0));
  expect_pose_near(*h.pose_at(1.005, 0.01), truth_at(1.0), 1e-12);
  EXPECT_FALSE(h.pose_at(0.999));
}

TEST(PoseHistory, OlderOrEqualStatesAreIgnored) {
  PoseHistory h(5.0);
  h.record(state_at(1.0));
  h.record(state_at(2.0));
  ArmState stale = state_at(1.5);
  stale.tcp_pose = {9, 9, 9, 0, 0, 0};
  h.record(stale);
  ArmState same = state_at(2.0);
  same.tcp_pose = {9, 9, 9, 0, 0, 0};
  h.record(same);
  EXPECT_EQ(h.size(), 2u);
  expect_pose_near(*h.pose_at(1.5), truth_at(1.5), 1e-9);
  expect_pose_near(h.newest()->T_base_flange, truth_at(2.0), 1e-12);
}

TEST(PoseHistory, WindowPrunesOldStates) {
  PoseHistory h(1.0);
  for (int i = 0; i <= 300; ++i) h.record(state_at(i * 0.01));  // 0 … 3 s
  // Kept: robot times in [2, 3] → 101 states.
  EXPECT_EQ(h.size(), 101u);
  EXPECT_FALSE(h.pose_at(1.99));
  EXPECT_TRUE(h.pose_at(2.0));
  EXPECT_DOUBLE_EQ(h.newest()->robot_time_s, 3.0);
}

TEST(PoseHistory, RejectsNonPositiveWindow) {
  EXPECT_THROW(PoseHistory(0.0), InputError);
  EXPECT_THROW(PoseHistory(-1.0), InputError);
}

TEST(PoseHistory, ClockMappingRecoversOffsetWithinTheLeastLatency) {
  // robot = steady + offset exactly at send; received = sent + latency, latency
  // in [0.5, 20] ms. The estimate is offset − (least latency in the window).
  const double offset_s = 1234.5678;
  const Clock::time_point t0 = Clock::time_point{} + std::chrono::seconds(1000);
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> latency_s(0.0005, 0.020);
  PoseHistory h(2.0);
  double least_latency_s = 1.0;
  for (int i = 0; i < 250; ++i) {  // 2 s at 125 Hz, all inside the window
    const double sent_steady_s = 1000.0 + i * 0.008;
    const double lat = latency_s(rng);
    least_latency_s = std::min(least_latency_s, lat);
    const auto received = t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(i * 0.008 + lat));
    h.record(state_at(sent_steady_s + offset_s, received));
  }
  const auto at = t0 + std::chrono::seconds(1);
  const auto mapped = h.robot_time_of(at);
  ASSERT_TRUE(mapped);
  const double truth = 1001.0 + offset_s;
  EXPECT_LE(*mapped, truth + 1e-6);                    // never ahead of the truth
  EXPECT_GE(*mapped, truth - least_latency_s - 1e-6);  // off by at most the least latency
}

TEST(PoseHistory, ClockOffsetFollowsTheWindow) {
  // An early sample with an unrealistically high offset must stop counting
  // once it leaves the window.
  const Clock::time_point base = Clock::time_point{} + std::chrono::seconds(500);
  auto at = [&](double s) { return base + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s)); };
  PoseHistory h(1.0);
  h.record(state_at(100.0, at(0.0) - std::chrono::milliseconds(300)));  // offset −400 + 0.3
  EXPECT_NEAR(*h.robot_time_of(at(0.0)), 100.3, 1e-6);
  for (int i = 1; i <= 200; ++i) h.record(state_at(100.0 + i * 0.01, at(i * 0.01)));  // offset exactly −400
  EXPECT_NEAR(*h.robot_time_of(at(3.0)), 103.0, 1e-6);
}

// An ArmStateReader fed by the test.
class FakeReader final : public ArmStateReader {
 public:
  void push(const ArmState& s) {
    {
      std::lock_guard lock(mu_);
      queue_.push_back(s);
    }
    cv_.notify_all();
  }
  Lifecycle lifecycle() const override { return Lifecycle::connected; }
  std::optional<ArmState> state() const override { return std::nullopt; }
  std::optional<ArmState> wait_for_next_state(double timeout_s) const override {
    std::unique_lock lock(mu_);
    if (!cv_.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] { return !queue_.empty(); }))
      return std::nullopt;
    ArmState s = queue_.front();
    queue_.pop_front();
    return s;
  }
  std::string describe() const override { return "fake"; }
  std::string last_problem() const override { return ""; }
  std::string controller_version() const override { return "fake"; }

 private:
  mutable std::mutex mu_;
  mutable std::condition_variable cv_;
  mutable std::deque<ArmState> queue_;
};

TEST(PoseHistoryRecorder, RecordsOnItsThreadWhileAnotherQueries) {
  FakeReader reader;
  PoseHistory history(10.0);
  constexpr int kStates = 2000;
  {
    PoseHistoryRecorder recorder(reader, history);
    std::atomic<bool> done{false};
    std::atomic<int> bad{0};
    std::thread query([&] {
      std::mt19937 rng(3);
      while (!done.load()) {
        const auto newest = history.newest();
        if (!newest) continue;
        std::uniform_real_distribution<double> t(0.0, newest->robot_time_s);
        const double ts = t(rng);
        const auto p = history.pose_at(ts);
        if (!p || (p->translation() - truth_at(ts).translation()).norm() > 1e-9) ++bad;
      }
    });
    for (int i = 0; i < kStates; ++i) reader.push(state_at(i * 0.002));
    // Generous: the recorder drains the queue far faster than this on any machine.
    const auto deadline = Clock::now() + std::chrono::seconds(30);
    while (history.size() < kStates && Clock::now() < deadline) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    done = true;
    query.join();
    EXPECT_EQ(history.size(), static_cast<std::size_t>(kStates));
    EXPECT_EQ(bad.load(), 0);
  }  // destructor stops the thread (would hang the test otherwise)
  reader.push(state_at(100.0));
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(history.size(), static_cast<std::size_t>(kStates));  // nothing records after destruction
}

}  // namespace
}  // namespace softpick
