// FramePipeline's hold for a fruit coming into view: on a moving belt the arm
// waits (up to picking.entering_hold_s) for a fruit cut by the upstream image
// border to be seen whole before it leaves to pick another, so the eye-in-hand
// camera does not miss it while the arm is away. Synthetic frames from the look
// pose, where the belt runs along +u (in over the left border).
#include "softpick/cell/frame_pipeline.hpp"

#include <gtest/gtest.h>

#include "picking_rig.hpp"
#include "softpick/vision/fruit_localizer.hpp"
#include "support/synthetic_scene.hpp"

namespace softpick {
namespace {

constexpr double kFrame_s = 1.0 / 30;
constexpr double kSpeed_px_s = 105;  // ≈ 0.1 m/s seen from the look pose

CellConfig belt_config(double hold_s) {
  CellConfig c = load_cell_config(testing::source_path("config/sim.yaml"));
  c.picking.entering_hold_s = hold_s;
  c.picking.tracking.belt_velocity_prior_m_s = {0.1, 0.0};
  return c;
}

/// Fruit A rides from the middle, fruit B from off the left edge (it comes into
/// view ≈ 0.25 s in and is whole ≈ 0.8 s in); `b_stuck`: B stays cut by the border.
cv::Mat frame_at(double t_s, bool b_stuck = false) {
  testing::SceneParams p;
  testing::FruitSpec a, b;
  a.u_px = 300 + kSpeed_px_s * t_s, a.v_px = 240;
  b.u_px = b_stuck ? 8 : -55 + kSpeed_px_s * t_s, b.v_px = 200;
  b.colour = testing::FruitColour::red;
  p.fruits = {a, b};
  return testing::render_scene(p).bgr;
}

struct Timeline {
  std::optional<double> first_plan_s, first_hold_s;
  std::size_t tracks_at_plan = 0;
  std::string hold;
};

Timeline run(const CellConfig& config, bool b_stuck, double until_s = 2.5) {
  FramePipeline pipeline(config, localizer_from_config(config));
  const Eigen::Isometry3d look = isometry_from_ur_pose(config.look_pose);
  Timeline out;
  for (int k = 0; k * kFrame_s < until_s; ++k) {
    const double t = k * kFrame_s;
    FrameResult r = pipeline.perceive(frame_at(t, b_stuck), t, look);
    pipeline.plan(r, t, look);
    if (!r.hold.empty() && !out.first_hold_s) out.first_hold_s = t, out.hold = r.hold;
    if (r.plan) {
      out.first_plan_s = t;
      out.tracks_at_plan = pipeline.tracker().tracks().size();
      break;
    }
  }
  return out;
}

TEST(FramePipelineHold, WaitsForAFruitComingIntoViewBeforeLeaving) {
  const Timeline without = run(belt_config(0.0), false);
  ASSERT_TRUE(without.first_plan_s) << "fruit A is never planned";
  EXPECT_FALSE(without.first_hold_s);
  const Timeline with = run(belt_config(1.0), false);
  ASSERT_TRUE(with.first_plan_s);
  ASSERT_TRUE(with.first_hold_s) << "no hold while B came into view";
  EXPECT_NE(with.hold.find("coming into view"), std::string::npos) << with.hold;
  // B's silhouette (semi-axis 25 px) is whole once its centre passes u ≈ 27 px.
  const double b_whole_s = (27 + 55) / kSpeed_px_s;
  EXPECT_GT(*with.first_plan_s, *without.first_plan_s);
  EXPECT_GE(*with.first_plan_s, b_whole_s - 2 * kFrame_s);
  EXPECT_EQ(with.tracks_at_plan, 2u) << "B must be tracked when the arm leaves";
}

TEST(FramePipelineHold, AFruitStuckAtTheBorderDelaysThePickByAtMostTheHold) {
  const Timeline without = run(belt_config(0.0), true);
  ASSERT_TRUE(without.first_plan_s);
  const Timeline with = run(belt_config(0.5), true);
  ASSERT_TRUE(with.first_plan_s) << "the hold never ended";
  ASSERT_TRUE(with.first_hold_s);
  EXPECT_NEAR(*with.first_plan_s - *with.first_hold_s, 0.5, 1.5 * kFrame_s);
}

TEST(FramePipelineHold, NoHoldOnAStaticTable) {
  CellConfig c = belt_config(1.0);
  c.picking.tracking.belt_velocity_prior_m_s = {0.0, 0.0};
  FramePipeline pipeline(c, localizer_from_config(c));
  const Eigen::Isometry3d look = isometry_from_ur_pose(c.look_pose);
  // Still fruit, one of them cut by the border: planned as soon as pickable.
  std::optional<FrameResult> last;
  for (int k = 0; k < 30; ++k) {
    FrameResult r = pipeline.perceive(frame_at(0.0, true), k * kFrame_s, look);
    pipeline.plan(r, k * kFrame_s, look);
    EXPECT_TRUE(r.hold.empty()) << r.hold;
    if (r.plan) {
      last = r;
      break;
    }
  }
  ASSERT_TRUE(last) << "the fruit on the table was never planned";
  EXPECT_EQ(last->entering, 0);
}

}  // namespace
}  // namespace softpick
