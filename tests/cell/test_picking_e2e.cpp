// End to end on the simulated cell, with the calibration shipped in calib/ (the
// one `softpick calibrate auto` produced on the simulated cell): the controller
// sees only frames and arm states; the score is the simulator's ground truth.
#include <gtest/gtest.h>

#include <fmt/format.h>

#include "picking_rig.hpp"

namespace softpick {
namespace {

using testing::belt_outcome;
using testing::sim_config;

class StaticTable : public ::testing::TestWithParam<std::uint32_t> {};

// Seven tables of eight fruit: 56 fruit over the suite (the 50). Each
// table must be cleared completely (≥ 99 % of 50 allows no miss in practice).
TEST_P(StaticTable, ClearsTheTableWithinTwoMillimetres) {
  const CellConfig config = sim_config("static_table.yaml", GetParam());
  auto hw = CellHardware::create(config);
  PickingCell cell(config, hw->arm(), hw->valve(), hw->camera(), hw->pose_history());
  RunLimits limits;
  limits.picks = 10;          // 8 fruit + room for a verified miss and a retry
  limits.duration_s = 120.0;  // generous on a loaded 2-core machine
  // Stop once the table is empty: the cell itself would wait for new fruit.
  std::thread watcher([&] {
    while (!cell.stop_requested()) {
      const auto s = hw->simulator()->score().report();
      if (s.fruit_seen > 0 && s.picked + s.damaged + s.dropped >= s.fruit_seen) cell.request_stop();
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });
  const RunSummary summary = cell.run(limits);
  cell.request_stop();
  watcher.join();
  const sim::ScoreReport score = hw->simulator()->score().report();
  SCOPED_TRACE(hw->simulator()->score().summary());
  EXPECT_FALSE(summary.fault) << summary.stop_reason;
  EXPECT_EQ(score.picked, score.fruit_seen);
  EXPECT_EQ(score.damaged, 0);
  EXPECT_EQ(score.dropped, 0);
  ASSERT_GT(score.loc_err_count, 0);
  EXPECT_LE(score.loc_err_mm_p95, 2.0);
  EXPECT_EQ(summary.picks_attempted - summary.picks_verified_missed, summary.picks_succeeded);
}

INSTANTIATE_TEST_SUITE_P(Seeds, StaticTable, ::testing::Values(1u, 2u, 3u, 4u, 5u, 6u, 7u));

void run_belt(const std::string& scene, std::uint32_t seed, double duration_s, double min_rate) {
  const CellConfig config = sim_config(scene, seed);
  auto hw = CellHardware::create(config);
  PickingCell cell(config, hw->arm(), hw->valve(), hw->camera(), hw->pose_history());
  RunLimits limits;
  limits.duration_s = duration_s;
  const RunSummary summary = cell.run(limits);
  const sim::Score score = hw->simulator()->score();
  SCOPED_TRACE(score.summary());
  EXPECT_FALSE(summary.fault) << summary.stop_reason;
  const auto outcome = belt_outcome(score, testing::initial_fruit_ids(config));
  ASSERT_GE(outcome.settled, 10) << "too few fruit reached the end of their ride to judge";
  EXPECT_GE(outcome.rate(), min_rate) << fmt::format("{} of {} settled fruit picked", outcome.picked, outcome.settled);
  EXPECT_EQ(score.report().damaged, 0);
}

// 0.1 m/s: a fruit every 5 s ± 30 %; 0.3 m/s: every 6 s ± 20 % (see the scenes).
TEST(SlowBelt, PicksAtLeast98Percent) { run_belt("slow_belt.yaml", 7, 100.0, 0.98); }

TEST(FastBelt, PicksAtLeast90Percent) { run_belt("fast_belt.yaml", 7, 100.0, 0.90); }

}  // namespace
}  // namespace softpick
