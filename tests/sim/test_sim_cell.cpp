// The simulated cell: the deterministic CellModel driven by scripted arm states
// and valve commands, and the SimCell wiring (valve → gripper, camera → frames).
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "softpick/core/errors.hpp"
#include "softpick/core/pose.hpp"
#include "softpick/sim/sim_cell.hpp"

namespace softpick::sim {
namespace {

constexpr double kDt = 0.002;

Scene test_scene(double speed_m_s) {
  Scene s;
  s.name = "test";
  s.seed = 3;
  s.belt.speed_m_s = speed_m_s;
  s.fruit.spawn_interval_s = 0.8;
  s.fruit.count = 0;
  s.fruit.types = {FruitTypeSpec{"apple", 65, 80, {40, 40, 200}, 1.0}, FruitTypeSpec{"lime", 45, 55, {40, 200, 80}, 1.0}};
  s.fruit.touching_probability = 0.0;
  CameraIntrinsics k;
  k.image_width_px = 160;
  k.image_height_px = 120;
  k.fx_px = k.fy_px = 150;
  k.cx_px = 80;
  k.cy_px = 60;
  s.camera.intrinsics = k;
  return s;
}

Eigen::Isometry3d flange_with_tip_at(const Eigen::Vector3d& tip) {
  return isometry_from_ur_pose({tip.x(), tip.y(), tip.z() + 0.12, M_PI, 0, 0});
}

Fruit apple_at(const Eigen::Vector3d& c) {
  Fruit f;
  f.type = "apple";
  f.diameter_mm = 70;
  f.semi_axes_m = {0.035, 0.035, 0.033};
  f.position_m = c;
  return f;
}

// An oracle picker that reads the world's truth (only a test may): it aims at
// where the nearest reachable fruit will be at closure, carries it to the bin,
// vents, and repeats. Deterministic: a pure function of the model's state.
Score run_oracle(std::uint32_t seed, double duration_s, double aim_error_m) {
  CellModel m(test_scene(0.1), seed);
  const Eigen::Vector3d home(0.0, -0.40, 0.25);
  const Eigen::Vector3d bin_tip(m.bin().centre_xy_m.x(), m.bin().centre_xy_m.y(), 0.15);
  enum class Phase { idle, closing, carrying, venting } phase = Phase::idle;
  double phase_t = 0;
  Eigen::Vector3d tip = home;
  std::uint64_t target = 0;
  for (int i = 1; i * kDt <= duration_s; ++i) {
    const double t = i * kDt;
    switch (phase) {
      case Phase::idle: {
        // A fruit whose centre will be within 0.15 m of the robot's x = 0 line at closure.
        for (const auto& f : m.world().fruits()) {
          const Eigen::Vector3d at_closure = f.position_m + f.velocity_m_s * 0.150;
          if (std::abs(at_closure.x()) < 0.15) {
            target = f.id;
            tip = at_closure + Eigen::Vector3d(aim_error_m, 0, 0);
            m.valve_command(true, t);
            phase = Phase::closing;
            phase_t = t;
            break;
          }
        }
        break;
      }
      case Phase::closing:
        if (t - phase_t >= 0.2) {
          tip = m.gripper().held() ? bin_tip : home;
          phase = m.gripper().held() ? Phase::carrying : Phase::venting;
          phase_t = t;
          if (phase == Phase::venting) m.valve_command(false, t);
        }
        break;
      case Phase::carrying:
        if (t - phase_t >= 0.5) {
          m.valve_command(false, t);
          phase = Phase::venting;
          phase_t = t;
        }
        break;
      case Phase::venting:
        if (t - phase_t >= 0.2) {
          tip = home;
          phase = Phase::idle;
        }
        break;
    }
    (void)target;
    m.step(t, flange_with_tip_at(tip), Eigen::Vector3d::Zero());
  }
  return m.score();
}

TEST(CellModelTest, OraclePickerPicksWithSubMillimetreError) {
  const ScoreReport r = run_oracle(11, 12.0, 0.0).report();
  EXPECT_GT(r.picked, 5);
  EXPECT_EQ(r.missed + r.knocked + r.dropped, 0);
  EXPECT_GT(r.fruit_seen, r.picked);
  EXPECT_GT(r.left_belt, 0);  // fruit out of the oracle's reach ride off the end
  // The belt moves 0.2 mm per control cycle, the closure is evaluated on a cycle.
  EXPECT_LT(r.loc_err_mm_max, 0.5);
  EXPECT_GT(r.picks_per_min, 0);
}

TEST(CellModelTest, AimingOffByMoreThanTheCaptureRadiusNeverPicks) {
  const ScoreReport r = run_oracle(11, 6.0, 0.025).report();
  EXPECT_EQ(r.picked, 0);
  EXPECT_GT(r.knocked, 0);
}

TEST(CellModelTest, SameSeedSameCommandsGiveIdenticalScores) {
  const std::string a = run_oracle(5, 6.0, 0.008).to_json();
  const std::string b = run_oracle(5, 6.0, 0.008).to_json();
  EXPECT_EQ(a, b);
  EXPECT_NE(a, run_oracle(6, 6.0, 0.008).to_json());  // the seed matters
}

TEST(CellModelTest, ScriptedPickIntoTheBinRecordsTruthAndGraspPoint) {
  CellModel m(test_scene(0.0), 1);
  const Eigen::Vector3d c(0.05, -0.40, 0.033);
  const auto id = m.world().add_fruit(apple_at(c));
  const Eigen::Vector3d aim = c + Eigen::Vector3d(0.006, 0.008, 0.0);
  int i = 1;
  auto run_until = [&](double t_end, const Eigen::Vector3d& tip) {
    for (; i * kDt <= t_end + 1e-9; ++i) m.step(i * kDt, flange_with_tip_at(tip), Eigen::Vector3d::Zero());
  };
  m.valve_command(true, 0.1);
  run_until(0.4, aim);
  EXPECT_FALSE(m.world().find_fruit(id));  // held: no longer on the table
  run_until(1.0, Eigen::Vector3d(m.bin().centre_xy_m.x(), m.bin().centre_xy_m.y(), 0.2));
  m.valve_command(false, 1.0);
  run_until(1.5, Eigen::Vector3d(m.bin().centre_xy_m.x(), m.bin().centre_xy_m.y(), 0.2));
  const Score s = m.score();
  ASSERT_EQ(s.records().size(), 1u);
  const FateRecord& r = s.records()[0];
  EXPECT_EQ(r.fate, Fate::picked);
  EXPECT_EQ(r.fruit_id, static_cast<int>(id));
  EXPECT_EQ(r.fruit_type, "apple");
  ASSERT_TRUE(r.grasp_time_s);
  EXPECT_NEAR(*r.grasp_time_s, 0.25, kDt + 1e-9);
  EXPECT_TRUE(r.fruit_centre_m->isApprox(c, 1e-12));
  EXPECT_TRUE(r.grasp_point_m->isApprox(aim, 1e-9));
  EXPECT_NEAR(*r.loc_err_mm(), 10.0, 1e-6);
}

// Closes 25 mm off the fruit's axis at mid-height: the fingers hit it. Returns
// the fruit's position after the knock.
Eigen::Vector3d knock(std::uint32_t seed, const Eigen::Vector3d& c, const Eigen::Vector3d& aim) {
  CellModel m(test_scene(0.0), seed);
  const auto id = m.world().add_fruit(apple_at(c));
  m.valve_command(true, 0.1);
  for (int i = 1; i * kDt <= 0.5 + 1e-9; ++i) m.step(i * kDt, flange_with_tip_at(aim), Eigen::Vector3d::Zero());
  const Score s = m.score();
  EXPECT_EQ(s.records().size(), 1u);
  if (!s.records().empty()) {
    EXPECT_EQ(s.records()[0].fate, Fate::knocked);
  }
  const Fruit* f = m.world().find_fruit(id);
  EXPECT_TRUE(f);
  return f ? f->position_m : Eigen::Vector3d::Constant(std::nan(""));
}

TEST(CellModelTest, KnockedFruitIsPushedAwayFromTheGripperAxis) {
  const Eigen::Vector3d c(0.05, -0.40, 0.033);
  const Eigen::Vector3d aim = c + Eigen::Vector3d(-0.025, 0.0, 0.0);  // the axis passes 25 mm to the fruit's −x
  const Eigen::Vector3d p = knock(1, c, aim);
  const Eigen::Vector3d moved = p - c;
  EXPECT_NEAR(moved.z(), 0.0, 1e-12);  // it slides on the belt
  EXPECT_GE(moved.head<2>().norm(), 0.02 - 1e-9);
  EXPECT_LE(moved.head<2>().norm(), 0.05 + 1e-9);
  // Away from the axis: along +x, within the ±0.3 rad jitter.
  EXPECT_GT(moved.x() / moved.head<2>().norm(), std::cos(0.3) - 1e-9);
  // Deterministic per seed, and the seed matters.
  EXPECT_TRUE(knock(1, c, aim).isApprox(p, 1e-15));
  EXPECT_GT((knock(2, c, aim) - p).norm(), 1e-4);
}

TEST(CellModelTest, KnockedFruitStaysBetweenTheRails) {
  // Near the belt's edge and shoved outwards: it stops against the rail.
  const Scene s = test_scene(0.0);
  const double half_w = 0.5 * s.belt.width_m;
  const Eigen::Vector2d across = s.belt.across();
  const Eigen::Vector2d edge = s.belt.centre_xy_m + (half_w - 0.04) * across;
  const Eigen::Vector3d c(edge.x(), edge.y(), 0.033);
  const Eigen::Vector3d aim = c - 0.025 * Eigen::Vector3d(across.x(), across.y(), 0.0);
  const Eigen::Vector3d p = knock(3, c, aim);
  const double w = across.dot(p.head<2>() - s.belt.centre_xy_m);
  EXPECT_LE(w, half_w - 0.035 + 1e-9);
  EXPECT_GE(w, half_w - 0.04 - 1e-9);  // it did move outwards (or at least not inwards)
}

TEST(CellModelTest, VentAwayFromTheBinIsDropped) {
  CellModel m(test_scene(0.0), 1);
  const Eigen::Vector3d c(0.05, -0.40, 0.033);
  m.world().add_fruit(apple_at(c));
  m.valve_command(true, 0.0);
  for (int i = 1; i <= 150; ++i) m.step(i * kDt, flange_with_tip_at(c), Eigen::Vector3d::Zero());
  m.valve_command(false, 0.3);
  for (int i = 151; i <= 300; ++i) m.step(i * kDt, flange_with_tip_at(c + Eigen::Vector3d(0, 0, 0.1)), Eigen::Vector3d::Zero());
  const Score s = m.score();
  ASSERT_EQ(s.records().size(), 1u);
  EXPECT_EQ(s.records()[0].fate, Fate::dropped);
}

TEST(CellModelTest, FruitRidingOffTheBeltIsLeftUnpicked) {
  CellModel m(test_scene(0.3), 2);
  const Fruit* first = &m.world().fruits().front();
  const auto id = first->id;
  for (int i = 1; i * kDt <= 5.0; ++i) m.step(i * kDt, flange_with_tip_at({0, -0.4, 0.3}), Eigen::Vector3d::Zero());
  const Score s = m.score();
  bool found = false;
  for (const auto& r : s.records())
    if (r.fruit_id == static_cast<int>(id)) found = r.fate == Fate::left_belt;
  EXPECT_TRUE(found);
  EXPECT_EQ(s.report().left_belt + static_cast<int>(m.world().fruits().size()), s.report().fruit_seen);
}

TEST(SimCellTest, ValveDrivesTheGripperAndCameraStampsRobotTime) {
  SimCell cell(test_scene(0.1));
  auto valve = cell.make_valve();
  valve->configure();
  valve->activate();
  valve->inflate();
  // Wait (bounded) for the robot clock to pass the inflate time.
  const double t0 = cell.controller().robot_time_s();
  for (int i = 0; i < 300 && cell.controller().robot_time_s() < t0 + 0.3; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ASSERT_GE(cell.controller().robot_time_s(), t0 + 0.3);
  EXPECT_GT(cell.gripper_pressure_kpa(), 0.95 * 50.0 - 1e-6);
  valve->vent();

  auto camera = cell.make_camera();
  EXPECT_EQ(camera->width_px(), 160);
  const auto f1 = camera->grab(2.0);
  const auto f2 = camera->grab(2.0);
  ASSERT_TRUE(f1 && f2);
  EXPECT_EQ(f1->bgr.cols, 160);
  EXPECT_EQ(f1->bgr.rows, 120);
  EXPECT_EQ(f1->bgr.type(), CV_8UC3);
  EXPECT_EQ(f2->index, 1u);
  EXPECT_GE(f1->robot_time_s, t0 + 0.3);
  EXPECT_GE(f2->robot_time_s, f1->robot_time_s + 1.0 / 30 - 1e-9);  // at most 30 fps on the robot clock

  cell.stop();
  valve.reset();
  // The camera outlives the cell: it says so instead of rendering stale state.
  auto late = cell.make_camera();
  EXPECT_TRUE(late->grab(0.1));  // stopped but alive: still renders the last instant
}

TEST(SimCellTest, CameraOutlivingTheCellThrows) {
  std::unique_ptr<Camera> camera;
  {
    SimCell cell(test_scene(0.0));
    camera = cell.make_camera();
  }
  EXPECT_THROW(camera->grab(0.1), HardwareError);
}

}  // namespace
}  // namespace softpick::sim
