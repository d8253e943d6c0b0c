// The pneumatic soft-gripper model: pressure timing, and scripted grasps at
// known offsets from a fruit whose true centre is known.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "softpick/core/errors.hpp"
#include "softpick/core/pose.hpp"
#include "softpick/sim/score.hpp"
#include "softpick/sim/soft_gripper.hpp"

namespace softpick::sim {
namespace {

constexpr double kDt = 0.002;  // the controller's 500 Hz cycle

// Flange pointing straight down (tool z = −base z) with the fingertips at `tip`.
Eigen::Isometry3d flange_with_tip_at(const Eigen::Vector3d& tip, double tool_length_m = 0.12) {
  return isometry_from_ur_pose({tip.x(), tip.y(), tip.z() + tool_length_m, M_PI, 0, 0});
}

GraspCandidate fruit_at(const Eigen::Vector3d& c, double diameter_m = 0.070, int id = 7) {
  return GraspCandidate{id, c, diameter_m, diameter_m * 0.95};
}

struct GripRun {
  std::vector<GraspEvent> grasps;
  std::vector<ReleaseEvent> releases;
};

// Steps the gripper from t0 to t1 with a fixed flange and fruit list.
void step_span(SoftGripper& g, double t0, double t1, const Eigen::Isometry3d& flange,
               const std::vector<GraspCandidate>& fruit, GripRun& run,
               const Eigen::Vector3d& velocity = Eigen::Vector3d::Zero()) {
  const int n = static_cast<int>(std::lround((t1 - t0) / kDt));
  for (int i = 0; i <= n; ++i) {
    const auto r = g.step(t0 + i * kDt, flange, velocity, fruit);
    if (r.grasp) run.grasps.push_back(*r.grasp);
    if (r.release) run.releases.push_back(*r.release);
  }
}

// Inflates at t = 1 s with the fingertips offset by (dx, dy, dz) from the fruit centre.
GripRun grasp_with_offset(double dx, double dy, double dz, SoftGripperParams p = {}, double diameter_m = 0.070) {
  SoftGripper g(p);
  const Eigen::Vector3d c(0.1, -0.4, 0.035);
  const std::vector<GraspCandidate> fruit{fruit_at(c, diameter_m)};
  const auto flange = flange_with_tip_at(c + Eigen::Vector3d(dx, dy, dz), p.tool_length_m);
  GripRun run;
  step_span(g, 0.0, 0.998, flange, fruit, run);
  g.command(true, 1.0);
  step_span(g, 1.0, 1.4, flange, fruit, run);
  return run;
}

TEST(SoftGripperPressure, ClosedExactlyAfterInflateTimeAndOpenAfterVentTime) {
  SoftGripperParams p;
  SoftGripper g(p);
  EXPECT_DOUBLE_EQ(g.pressure_kpa_at(0.5), 0.0);
  g.command(true, 1.0);
  EXPECT_FALSE(g.is_closed_at(1.0 + p.inflate_time_s - 0.002));
  EXPECT_TRUE(g.is_closed_at(1.0 + p.inflate_time_s));
  EXPECT_NEAR(g.pressure_kpa_at(1.0 + p.inflate_time_s), p.closed_fraction * p.supply_pressure_kpa, 1e-9);
  // Pressure rises monotonically toward supply and never exceeds it.
  double last = 0;
  for (double t = 1.0; t < 3.0; t += 0.01) {
    const double pk = g.pressure_kpa_at(t);
    EXPECT_GE(pk, last);
    EXPECT_LE(pk, p.supply_pressure_kpa);
    last = pk;
  }
  EXPECT_NEAR(g.pressure_kpa_at(5.0), p.supply_pressure_kpa, 1e-6);
  g.command(false, 5.0);
  EXPECT_NEAR(g.pressure_kpa_at(5.0 + p.vent_time_s), p.open_fraction * p.supply_pressure_kpa, 1e-6);
  EXPECT_GT(g.pressure_kpa_at(5.0 + p.vent_time_s / 2), p.open_fraction * p.supply_pressure_kpa);
}

TEST(SoftGripperPressure, InflateTimeIsConfigurable) {
  SoftGripperParams p;
  p.inflate_time_s = 0.300;
  SoftGripper g(p);
  g.command(true, 2.0);
  EXPECT_FALSE(g.is_closed_at(2.29));
  EXPECT_TRUE(g.is_closed_at(2.30));
  // The grasp is evaluated at the first control step at which the gripper is closed.
  const GripRun run = grasp_with_offset(0, 0, 0, p);
  ASSERT_EQ(run.grasps.size(), 1u);
  EXPECT_NEAR(run.grasps[0].time_s, 1.300, 1e-9);
}

TEST(SoftGripperPressure, ClosureFollowsTheTable) {
  SoftGripperParams p;
  p.closure_table = {{0, 0}, {20, 10}, {40, 30}};
  p.supply_pressure_kpa = 40;
  SoftGripper g(p);
  g.command(true, 0.0);
  for (double t : {0.01, 0.05, 0.1, 0.3}) {
    const double pk = g.pressure_kpa_at(t);
    const double expected = pk <= 20 ? pk / 2 : 10 + (pk - 20);
    EXPECT_NEAR(g.closure_mm_at(t), expected, 1e-9) << "at " << t << " s, " << pk << " kPa";
  }
  // Contact: open radius 45 mm, a 60 mm fruit needs 15 mm closure → 25 kPa.
  EXPECT_NEAR(g.contact_pressure_kpa(0.060), 25.0, 1e-9);
  EXPECT_TRUE(std::isinf(g.contact_pressure_kpa(0.010)));  // the fingers never reach a 10 mm fruit
}

TEST(SoftGripperGrasp, InsideCaptureRadiusAtMidHeightIsCaptured) {
  const GripRun run = grasp_with_offset(0.010, -0.005, 0.004);
  ASSERT_EQ(run.grasps.size(), 1u);
  const GraspEvent& e = run.grasps[0];
  EXPECT_EQ(e.outcome, GraspOutcome::captured);
  EXPECT_EQ(e.fruit_id, 7);
  EXPECT_NEAR(e.time_s, 1.150, 1e-9);
  EXPECT_NEAR(e.perp_m, std::hypot(0.010, 0.005), 1e-9);
  EXPECT_NEAR(e.along_m, 0.004, 1e-9);  // the fingertips are 4 mm above the centre
  EXPECT_TRUE(e.grasp_point_m.isApprox(Eigen::Vector3d(0.11, -0.405, 0.039), 1e-12));
  EXPECT_TRUE(run.releases.empty());
}

TEST(SoftGripperGrasp, OutsideCaptureRadiusKnocksTheFruit) {
  const GripRun run = grasp_with_offset(0.020, 0.0, 0.0);  // capture radius 15 mm
  ASSERT_EQ(run.grasps.size(), 1u);
  EXPECT_EQ(run.grasps[0].outcome, GraspOutcome::knocked);
  EXPECT_EQ(run.grasps[0].fruit_id, 7);
}

TEST(SoftGripperGrasp, CaptureRadiusIsConfigurable) {
  SoftGripperParams p;
  p.capture_radius_m = 0.025;
  EXPECT_EQ(grasp_with_offset(0.020, 0.0, 0.0, p).grasps.at(0).outcome, GraspOutcome::captured);
}

TEST(SoftGripperGrasp, FingertipsTooHighMiss) {
  const GripRun run = grasp_with_offset(0.0, 0.0, 0.020);  // height tolerance 12 mm
  ASSERT_EQ(run.grasps.size(), 1u);
  EXPECT_EQ(run.grasps[0].outcome, GraspOutcome::missed);
  EXPECT_EQ(run.grasps[0].fruit_id, 7);
}

TEST(SoftGripperGrasp, FingertipsTooLowKnock) {
  const GripRun run = grasp_with_offset(0.0, 0.0, -0.020);
  ASSERT_EQ(run.grasps.size(), 1u);
  EXPECT_EQ(run.grasps[0].outcome, GraspOutcome::knocked);
}

TEST(SoftGripperGrasp, NothingInReachIsAnEmptyMiss) {
  const GripRun run = grasp_with_offset(0.300, 0.0, 0.0);
  ASSERT_EQ(run.grasps.size(), 1u);
  EXPECT_EQ(run.grasps[0].outcome, GraspOutcome::missed);
  EXPECT_EQ(run.grasps[0].fruit_id, -1);
}

TEST(SoftGripperGrasp, TiltedToolUsesTheToolAxis) {
  // Tool tilted 20° about base x: the fingertips lie along the tilted axis.
  SoftGripper g;
  const Eigen::Vector3d c(0.1, -0.4, 0.035);
  Eigen::Isometry3d flange = isometry_from_ur_pose({0, 0, 0, M_PI, 0, 0});
  flange.linear() = Eigen::AngleAxisd(20 * M_PI / 180, Eigen::Vector3d::UnitX()) * flange.linear();
  flange.translation() = c - 0.12 * flange.linear().col(2);
  EXPECT_TRUE(g.grasp_point(flange).isApprox(c, 1e-12));
  GripRun run;
  g.command(true, 0.0);
  step_span(g, 0.0, 0.2, flange, {fruit_at(c)}, run);
  ASSERT_EQ(run.grasps.size(), 1u);
  EXPECT_EQ(run.grasps[0].outcome, GraspOutcome::captured);
  EXPECT_NEAR(run.grasps[0].perp_m, 0.0, 1e-12);
}

TEST(SoftGripperGrasp, TooMuchPressureForASmallFruitDamagesIt) {
  SoftGripper g;
  // Damage table: a 38 mm fruit survives 35 + 8/10·13 = 45.4 kPa < 0.95 × 50 kPa.
  EXPECT_NEAR(g.damage_pressure_kpa(0.038), 45.4, 1e-9);
  const Eigen::Vector3d c(0.1, -0.4, 0.019);
  const std::vector<GraspCandidate> small{fruit_at(c, 0.038)};
  const auto flange = flange_with_tip_at(c);
  GripRun run;
  g.command(true, 0.0);
  step_span(g, 0.0, 0.5, flange, small, run);
  ASSERT_EQ(run.grasps.size(), 1u);
  EXPECT_EQ(run.grasps[0].outcome, GraspOutcome::captured);
  ASSERT_TRUE(g.held());
  EXPECT_TRUE(g.held()->damaged);
  g.command(false, 0.5);
  step_span(g, 0.5, 0.8, flange, {}, run);
  ASSERT_EQ(run.releases.size(), 1u);
  EXPECT_TRUE(run.releases[0].damaged);
  EXPECT_EQ(fate_of_release(run.releases[0], BinRegion{}), Fate::damaged);
}

TEST(SoftGripperGrasp, AnOverPressurePeakShorterThanTheDwellDoesNotBruise) {
  // The 38 mm fruit above (damaged above 45.4 kPa), eased by vent pulses right
  // after the closure: its pressure dips below the threshold before 0.2 s pass.
  const Eigen::Vector3d c(0.1, -0.4, 0.019);
  auto hold = [&](bool eased) {
    SoftGripper g;
    GripRun run;
    g.command(true, 0.0);
    const auto flange = flange_with_tip_at(c);
    const std::vector<GraspCandidate> small{fruit_at(c, 0.038)};
    double t = 0;
    for (; t < 1.0 && !g.held(); t += 0.002) step_span(g, t, t + 0.002, flange, small, run);
    EXPECT_TRUE(g.held());
    for (double end = t + 1.0; t < end; t += 0.05) {
      if (eased && g.pressure_kpa_at(t) > 42) {
        g.command(false, t);
        step_span(g, t, t + 0.006, flange, small, run);
        g.command(true, t + 0.006);
      }
      step_span(g, t, t + 0.05, flange, small, run);
    }
    EXPECT_TRUE(g.held()) << (eased ? "eased" : "full pressure");
    return g.held() && g.held()->damaged;
  };
  EXPECT_TRUE(hold(false)) << "a second at the full 50 kPa bruises it";
  EXPECT_FALSE(hold(true)) << "eased within the dwell, it survives";
}

TEST(SoftGripperGrasp, TheSmallestSceneFruitSurvivesTheSupplyPressure) {
  // 45 mm (the smallest lime in config/scenes): survives 55 kPa > the 50 kPa supply.
  SoftGripper g;
  EXPECT_NEAR(g.damage_pressure_kpa(0.045), 55.0, 1e-9);
  const Eigen::Vector3d c(0.1, -0.4, 0.0225);
  GripRun run;
  g.command(true, 0.0);
  step_span(g, 0.0, 1.0, flange_with_tip_at(c), {fruit_at(c, 0.045)}, run);
  ASSERT_EQ(run.grasps.size(), 1u);
  EXPECT_EQ(run.grasps[0].outcome, GraspOutcome::captured);
  ASSERT_TRUE(g.held());
  EXPECT_GT(g.held()->max_pressure_kpa, 0.95 * 50.0);  // the full supply reached it
  EXPECT_FALSE(g.held()->damaged);
}

TEST(SoftGripperGrasp, LowerSupplyPressureSparesASmallFruit) {
  // A 38 mm fruit: touched from 30 + 4/7·10 ≈ 35.7 kPa, damaged above 45.4 kPa.
  const Eigen::Vector3d c(0.1, -0.4, 0.019);
  auto hold = [&](double supply_kpa) {
    SoftGripperParams p;
    p.supply_pressure_kpa = supply_kpa;
    SoftGripper g(p);
    GripRun run;
    g.command(true, 0.0);
    step_span(g, 0.0, 1.0, flange_with_tip_at(c), {fruit_at(c, 0.038)}, run);
    EXPECT_EQ(run.grasps.at(0).outcome, GraspOutcome::captured) << supply_kpa << " kPa";
    EXPECT_TRUE(g.held()) << supply_kpa << " kPa";
    return g.held() && g.held()->damaged;
  };
  EXPECT_FALSE(hold(40.0));
  EXPECT_TRUE(hold(50.0));
}

TEST(SoftGripperGrasp, TooLittlePressureClosesShortOfASmallFruit) {
  SoftGripperParams p;
  p.supply_pressure_kpa = 34;  // a 38 mm fruit needs 30 + 4/7·10 ≈ 35.7 kPa to be touched
  SoftGripper g(p);
  const Eigen::Vector3d c(0.1, -0.4, 0.019);
  GripRun run;
  g.command(true, 0.0);
  step_span(g, 0.0, 1.0, flange_with_tip_at(c), {fruit_at(c, 0.038)}, run);
  ASSERT_EQ(run.grasps.size(), 1u);
  EXPECT_EQ(run.grasps[0].outcome, GraspOutcome::missed);
  EXPECT_FALSE(g.held());
}

// Captures at the belt, carries the fruit to `release_tip`, vents there.
GripRun carry_and_vent(const Eigen::Vector3d& release_tip, SoftGripper& g) {
  const Eigen::Vector3d c(0.1, -0.4, 0.035);
  GripRun run;
  g.command(true, 0.0);
  step_span(g, 0.0, 0.3, flange_with_tip_at(c + Eigen::Vector3d(0.005, 0, 0)), {fruit_at(c)}, run);
  step_span(g, 0.302, 1.0, flange_with_tip_at(release_tip), {}, run);  // the arm moved there
  EXPECT_TRUE(g.held());
  if (g.held()) {
    // Carried rigidly: the centre keeps its 5 mm offset from the axis.
    EXPECT_TRUE(g.held()->centre_m.isApprox(release_tip + Eigen::Vector3d(-0.005, 0, 0), 1e-9));
  }
  g.command(false, 1.0);
  step_span(g, 1.0, 1.3, flange_with_tip_at(release_tip), {}, run);
  return run;
}

TEST(SoftGripperRelease, VentOverTheBinIsPicked) {
  SoftGripper g;
  BinRegion bin;  // centre (0.45, 0), ±0.15 m
  const GripRun run = carry_and_vent(Eigen::Vector3d(0.45, 0.02, 0.20), g);
  ASSERT_EQ(run.releases.size(), 1u);
  const ReleaseEvent& r = run.releases[0];
  EXPECT_EQ(r.cause, ReleaseCause::vented);
  EXPECT_EQ(fate_of_release(r, bin), Fate::picked);
  // Released when the fingertips leave the 70 mm fruit: closure below 10 mm,
  // i.e. under 50·(4/8)… = 15 kPa, reached τ·ln(50/15) after the vent.
  const double tau = g.params().vent_time_s / std::log(1 / g.params().open_fraction);
  const double expected = 1.0 + tau * std::log(g.params().supply_pressure_kpa / g.contact_pressure_kpa(0.070));
  EXPECT_NEAR(g.contact_pressure_kpa(0.070), 15.0, 1e-9);
  EXPECT_GE(r.time_s, expected - 1e-9);
  EXPECT_LT(r.time_s, expected + kDt + 1e-9);
  EXPECT_FALSE(g.held());
}

TEST(SoftGripperRelease, VentAwayFromTheBinIsDropped) {
  SoftGripper g;
  const GripRun run = carry_and_vent(Eigen::Vector3d(0.0, -0.3, 0.20), g);
  ASSERT_EQ(run.releases.size(), 1u);
  EXPECT_EQ(fate_of_release(run.releases[0], BinRegion{}), Fate::dropped);
}

TEST(SoftGripperRelease, HardAccelerationMakesTheFruitSlip) {
  SoftGripper g;
  const Eigen::Vector3d c(0.1, -0.4, 0.035);
  const auto flange = flange_with_tip_at(c);
  GripRun run;
  g.command(true, 0.0);
  step_span(g, 0.0, 0.3, flange, {fruit_at(c)}, run);
  ASSERT_TRUE(g.held());
  // 0.1 m/s gained in one 2 ms cycle = 50 m/s² > 30 m/s².
  const auto r = g.step(0.302, flange, Eigen::Vector3d(0.1, 0, 0), {});
  ASSERT_TRUE(r.release);
  EXPECT_EQ(r.release->cause, ReleaseCause::slipped);
  EXPECT_EQ(fate_of_release(*r.release, BinRegion{}), Fate::dropped);
  // Even above the bin a slipped fruit is dropped, not picked.
  ReleaseEvent over_bin = *r.release;
  over_bin.fruit_centre_m = Eigen::Vector3d(0.45, 0, 0.2);
  EXPECT_EQ(fate_of_release(over_bin, BinRegion{}), Fate::dropped);
}

TEST(SoftGripperGrasp, OneInflationIsOneGraspUntilVented) {
  SoftGripper g;
  const Eigen::Vector3d c(0.1, -0.4, 0.035);
  const auto far = flange_with_tip_at(c + Eigen::Vector3d(0.3, 0, 0));
  GripRun run;
  g.command(true, 0.0);
  step_span(g, 0.0, 0.5, far, {fruit_at(c)}, run);
  g.command(true, 0.5);  // repeated inflate: no new closure
  step_span(g, 0.502, 0.8, flange_with_tip_at(c), {fruit_at(c)}, run);
  ASSERT_EQ(run.grasps.size(), 1u);
  EXPECT_EQ(run.grasps[0].outcome, GraspOutcome::missed);
  g.command(false, 0.8);
  step_span(g, 0.802, 1.2, flange_with_tip_at(c), {fruit_at(c)}, run);
  g.command(true, 1.2);
  step_span(g, 1.202, 1.5, flange_with_tip_at(c), {fruit_at(c)}, run);
  ASSERT_EQ(run.grasps.size(), 2u);
  EXPECT_EQ(run.grasps[1].outcome, GraspOutcome::captured);
  EXPECT_NEAR(run.grasps[1].time_s, 1.2 + 0.15, 1e-9);
}

TEST(SoftGripperParamsCheck, BadValuesAreRejectedByName) {
  SoftGripperParams p;
  p.inflate_time_s = -0.1;
  try {
    SoftGripper g(p);
    FAIL() << "accepted a negative inflate time";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("inflate_time_s = -0.1"), std::string::npos) << e.what();
  }
  SoftGripperParams q;
  q.closure_table = {{0, 0}, {20, 15}, {10, 20}};
  try {
    SoftGripper g(q);
    FAIL() << "accepted a table whose pressure goes back";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("closure_table"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("x 10 after 20"), std::string::npos) << e.what();
  }
  SoftGripperParams r;
  r.damage_table = {{30, 50}, {60, 40}};
  EXPECT_THROW(SoftGripper{r}, InputError);
}

TEST(MonotoneTableTest, InterpolatesClampsAndInverts) {
  const MonotoneTable t({{0, 0}, {10, 5}, {20, 5}, {30, 25}}, "t");
  EXPECT_DOUBLE_EQ(t(-5), 0);
  EXPECT_DOUBLE_EQ(t(5), 2.5);
  EXPECT_DOUBLE_EQ(t(15), 5);
  EXPECT_DOUBLE_EQ(t(25), 15);
  EXPECT_DOUBLE_EQ(t(40), 25);
  EXPECT_DOUBLE_EQ(t.inverse(2.5), 5);
  EXPECT_DOUBLE_EQ(t.inverse(5), 10);  // first x reaching a flat value
  EXPECT_DOUBLE_EQ(t.inverse(15), 25);
}

}  // namespace
}  // namespace softpick::sim
