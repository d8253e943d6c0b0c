// The feedback stage of GRASP (where the stereo deformation monitor plugs in):
// called while the gripper closes and holds, able to abort the grasp.
#include <gtest/gtest.h>

#include <atomic>
#include <mutex>

#include "picking_rig.hpp"

namespace softpick {
namespace {

using testing::sim_config;

class RecordingFeedback final : public GraspFeedback {
 public:
  explicit RecordingFeedback(GraspFeedbackAction action) : action_(action) {}
  void begin(const GraspFeedbackContext& c) override {
    std::lock_guard lock(mu);
    ++begins;
    fruit_ids.push_back(c.fruit_id);
  }
  GraspFeedbackDecision update(const GraspFeedbackContext& c) override {
    std::lock_guard lock(mu);
    ++updates;
    if (c.phase == GraspPhase::holding) ++holding_updates;
    max_since_valve_on_s = std::max(max_since_valve_on_s, c.since_valve_on_s);
    return {action_, "test double says so"};
  }
  void end(const GraspFeedbackContext&, const std::string& outcome) override {
    std::lock_guard lock(mu);
    outcomes.push_back(outcome);
  }
  std::string name() const override { return "test double"; }

  std::mutex mu;
  int begins = 0, updates = 0, holding_updates = 0;
  double max_since_valve_on_s = 0;
  std::vector<int> fruit_ids;
  std::vector<std::string> outcomes;

 private:
  GraspFeedbackAction action_;
};

TEST(GraspFeedback, IsCalledWhileClosingAndHolding) {
  const CellConfig config = sim_config("static_table.yaml", 2);
  auto hw = CellHardware::create(config);
  RecordingFeedback feedback(GraspFeedbackAction::keep);
  PickingCellOptions o;
  o.feedback = &feedback;
  PickingCell cell(config, hw->arm(), hw->valve(), hw->camera(), hw->pose_history(), o);
  RunLimits limits;
  limits.picks = 2;
  limits.duration_s = 60;
  const RunSummary s = cell.run(limits);
  ASSERT_EQ(s.picks_attempted, 2) << s.stop_reason;
  EXPECT_EQ(feedback.begins, 2);
  ASSERT_EQ(feedback.outcomes.size(), 2u);
  EXPECT_EQ(feedback.outcomes[0], "released") << "watched through the carry until the vent";
  EXPECT_GT(feedback.holding_updates, 0);
  // It is called through the whole inflate dwell (≥ the valve's 0.15 s closing time).
  EXPECT_GE(feedback.max_since_valve_on_s, config.valve.inflate_time_s - 0.01);
  EXPECT_EQ(hw->simulator()->score().report().picked, 2);
}

TEST(GraspFeedback, AbortVentsAndLeavesTheFruit) {
  const CellConfig config = sim_config("static_table.yaml", 2);
  auto hw = CellHardware::create(config);
  RecordingFeedback feedback(GraspFeedbackAction::abort);
  PickingCellOptions o;
  o.feedback = &feedback;
  PickingCell cell(config, hw->arm(), hw->valve(), hw->camera(), hw->pose_history(), o);
  RunLimits limits;
  limits.picks = 1;
  limits.duration_s = 60;
  const RunSummary s = cell.run(limits);
  ASSERT_EQ(s.picks_attempted, 1) << s.stop_reason;
  ASSERT_EQ(feedback.outcomes.size(), 1u);
  EXPECT_EQ(feedback.outcomes[0], "aborted");
  EXPECT_EQ(feedback.updates, 1) << "the grasp goes on after an abort";
  const auto score = hw->simulator()->score().report();
  EXPECT_EQ(score.picked, 0);
  EXPECT_EQ(score.damaged + score.dropped, 0) << "an aborted grasp must not carry the fruit away";
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_LT(hw->simulator()->gripper_pressure_kpa(), 5.0);
}

}  // namespace
}  // namespace softpick
