// The stereo deformation monitor as the cell's feedback stage, on the simulated
// cell: built by the composition root from the config's monitor: section, fed by
// the simulated rig on the gripper, run during every grasp on its own thread.
#include <gtest/gtest.h>

#include "picking_rig.hpp"
#include "softpick/cell/monitor_feedback.hpp"

namespace softpick {
namespace {

using testing::sim_config;

TEST(MonitorFeedback, TheCompositionRootBuildsItAndItWatchesEveryGrasp) {
  CellConfig config = sim_config("static_table.yaml", 3);
  EXPECT_EQ(CellHardware::create(config)->feedback(), nullptr) << "disabled by default";
  config.monitor.enabled = true;
  auto hw = CellHardware::create(config);
  auto* monitor = dynamic_cast<StereoMonitorFeedback*>(hw->feedback());
  ASSERT_NE(monitor, nullptr);
  EXPECT_EQ(monitor->name(), "stereo-monitor");
  PickingCellOptions o;
  o.feedback = monitor;
  PickingCell cell(config, hw->arm(), hw->valve(), hw->camera(), hw->pose_history(), o);
  RunLimits limits;
  limits.picks = 1;
  limits.duration_s = 60;
  const RunSummary s = cell.run(limits);
  ASSERT_EQ(s.picks_attempted, 1) << s.stop_reason;
  // Pairs arrive during the grasp (≈ 30 per second) and show the fruit between
  // the fingers: a mesh of hundreds of vertices compared with the reference.
  EXPECT_GE(monitor->frames_processed(), 5);
  const auto m = monitor->latest();
  ASSERT_TRUE(m.has_value());
  EXPECT_GT(m->compared_vertices, 100);
  EXPECT_GE(m->max_indentation_mm, 0.0);
  EXPECT_LT(m->max_indentation_mm, config.monitor.abort_at_mm) << "a 2 mm squeeze of a sound fruit is no abort";
  EXPECT_EQ(hw->simulator()->score().report().picked, 1);
}

/// One run of the ripe-fruit scene (95 kPa supply: the full grip bruises every
/// fruit) with or without the monitor: the sim's score and the ease pulses.
struct RipeRun {
  sim::ScoreReport score;
  int eases = 0;
};

RipeRun run_ripe_fruit(bool with_monitor, std::uint32_t seed, int picks) {
  CellConfig config = sim_config("ripe_fruit.yaml", seed);
  config.monitor.enabled = with_monitor;
  auto hw = CellHardware::create(config);
  PickingCellOptions o;
  o.feedback = hw->feedback();
  PickingCell cell(config, hw->arm(), hw->valve(), hw->camera(), hw->pose_history(), o);
  RunLimits limits;
  limits.picks = picks;
  limits.duration_s = 90;
  const RunSummary s = cell.run(limits);
  EXPECT_EQ(s.picks_attempted, picks) << s.stop_reason;
  RipeRun r;
  r.score = hw->simulator()->score().report();
  r.eases = hw->feedback() ? static_cast<StereoMonitorFeedback*>(hw->feedback())->eases() : 0;
  return r;
}

TEST(MonitorFeedback, EasingTheGripSparesRipeFruitThatTheFullSupplyBruises) {
  constexpr int kPicks = 3;
  const RipeRun without = run_ripe_fruit(false, 2, kPicks);
  const RipeRun with = run_ripe_fruit(true, 2, kPicks);
  RecordProperty("damaged_without_monitor", without.score.damaged);
  RecordProperty("damaged_with_monitor", with.score.damaged);
  RecordProperty("ease_pulses", with.eases);
  EXPECT_EQ(without.score.damaged, kPicks) << "the scene's premise: the full 95 kPa bruises every ripe fruit";
  EXPECT_EQ(without.score.picked, 0);
  EXPECT_GE(with.eases, kPicks) << "the monitor eased every grasp";
  EXPECT_EQ(with.score.damaged, 0) << "eased within the bruising dwell, none is damaged";
  EXPECT_EQ(with.score.picked, kPicks);
}

}  // namespace
}  // namespace softpick
