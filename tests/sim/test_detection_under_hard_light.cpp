// The default (chroma) detector under one hard light, against the simulated
// cell's ground truth (issue 17, "Detection under hard light"): on the hard-light
// and changing-light scenes every fruit is found and its centroid is within 3 %
// of its diameter of its true silhouette's centroid, its cast shadow is not taken
// for fruit, and the detector as it was (lit pixels only) misses the bar.
// Frames come from the cell's look pose in config/sim.yaml, detected with its
// vision settings, as the cell detects them.
#include <gtest/gtest.h>

#include "softpick/config/cell_config.hpp"
#include "softpick/core/pose.hpp"
#include "softpick/sim/scene.hpp"
#include "softpick/vision/detector.hpp"
#include "support/sim_ground_truth.hpp"

namespace softpick {
namespace {

using testing::DetectionScore;
using testing::SimFrame;

const CellConfig& sim_config() {
  static const CellConfig config = load_cell_config(std::filesystem::path(SOFTPICK_SOURCE_DIR) / "config/sim.yaml");
  return config;
}

sim::Scene scene(const std::string& name) {
  return sim::load_scene(std::filesystem::path(SOFTPICK_SOURCE_DIR) / "config/scenes" / (name + ".yaml"));
}

SimFrame look_frame(const sim::Scene& s, std::uint32_t seed, double t_s) {
  return testing::render_sim_frame(s, seed, isometry_from_ur_pose(sim_config().look_pose), t_s);
}

DetectionScore detect_and_score(const SimFrame& frame, const DetectorSettings& settings) {
  return testing::score_detections(frame, detect_fruit(frame.bgr, settings));
}

/// The bar on one frame: every fruit found, nothing else, centroid ≤ 3 %
/// of the diameter; and the size the grasp is chosen by within 5 %.
void expect_within_bar(const DetectionScore& s, const std::string& what) {
  EXPECT_GE(s.judged, 6) << what << ": too few fruit in view to judge\n" << s.report;
  EXPECT_EQ(s.missed, 0) << what << "\n" << s.report;
  EXPECT_EQ(s.spurious, 0) << what << ": a shadow, rail or stain taken for fruit\n" << s.report;
  EXPECT_LE(s.worst_error_pct, 3.0) << what << "\n" << s.report;
  EXPECT_LE(s.worst_diameter_error_pct, 5.0) << what << "\n" << s.report;
}

// Measured when written (seeds 1–3): worst centroid error 1.63, 1.28, 0.79 % of
// the diameter; with the detector as it was 16.8 % (an apple's dark crescent).
TEST(HardLightDetection, EveryFruitWithinThreePercentOfItsDiameter) {
  const sim::Scene s = scene("hard_light");
  ASSERT_TRUE(s.lighting.hard_light.has_value());
  for (std::uint32_t seed = 1; seed <= 3; ++seed)
    expect_within_bar(detect_and_score(look_frame(s, seed, 0.0), sim_config().vision),
                      "hard_light seed " + std::to_string(seed));
}

// The light at each instant (config/scenes/changing_light.yaml): t = 0 s from the
// side across the belt at 40°, exposure 1.40; 3 s at 163°/52°, 1.55; 5.25 s from
// the far end at 55° and dimmest (1.05: the darkest shadows against the belt);
// 8 s at 143°/49°, 1.67; 12 s at 37°/31°, dim (1.06); 15 s along the belt, 25°,
// 1.67 (the longest shadows). Measured when written: worst 1.75 %.
TEST(HardLightDetection, ChangingLightEveryFruitWithinThreePercentOfItsDiameter) {
  const sim::Scene s = scene("changing_light");
  const Eigen::Isometry3d look = isometry_from_ur_pose(sim_config().look_pose);
  for (std::uint32_t seed = 1; seed <= 3; ++seed) {
    sim::World world(s, seed);
    sim::Renderer renderer(s, seed);
    for (const double t_s : {0.0, 3.0, 5.25, 8.0, 12.0, 15.0})
      expect_within_bar(detect_and_score(testing::render_sim_frame(renderer, world, look, t_s), sim_config().vision),
                        "changing_light seed " + std::to_string(seed) + " t " + std::to_string(t_s) + " s");
  }
}

// The detector as it was: no pixel darker than the lit floor (the shadowed side
// lost), no completion. The lit part's centroid moves towards the light.
TEST(HardLightDetection, WithoutTheShadowedSideTheCentroidMissesTheBar) {
  DetectorSettings old = sim_config().vision;
  old.chroma.shadow_relative_intensity = old.chroma.min_relative_intensity;
  old.chroma.complete_shadowed = false;
  const sim::Scene s = scene("hard_light");
  double worst = 0;
  for (std::uint32_t seed = 1; seed <= 3; ++seed)
    worst = std::max(worst, detect_and_score(look_frame(s, seed, 0.0), old).worst_error_pct);
  EXPECT_GT(worst, 10.0) << "measured 17 % when written";
  // The paper's method (section 3.3) keeps the largest bright region only.
  const SimFrame frame = look_frame(s, 1, 0.0);
  DetectorSettings threshold = sim_config().vision;
  threshold.method = DetectionMethod::threshold;
  EXPECT_LE(detect_fruit(frame.bgr, threshold).size(), 1u);
}

// Where the shadowed side is black (no ambient light at all, like the issue's
// photograph's dark half) only the completion can restore it: an ellipse (here a
// circle: the lit limb spans too short an arc for five parameters) fitted to the
// outline against lit belt. Measured when written over seeds 1–3: mean centroid
// error 3.2 % with it, 11.4 % without.
TEST(HardLightDetection, CompletionRestoresABlackShadowedSide) {
  sim::Scene s = scene("hard_light");
  s.lighting.hard_light->ambient = 0.0;
  DetectorSettings without = sim_config().vision;
  without.chroma.complete_shadowed = false;
  double with_sum = 0, without_sum = 0;
  int completed = 0;
  for (std::uint32_t seed = 1; seed <= 3; ++seed) {
    const SimFrame frame = look_frame(s, seed, 0.0);
    with_sum += detect_and_score(frame, sim_config().vision).mean_error_pct;
    without_sum += detect_and_score(frame, without).mean_error_pct;
    ChromaStats stats;
    detect_chroma(frame.bgr, sim_config().vision.chroma, &stats);
    completed += stats.completed;
  }
  EXPECT_GE(completed, 12) << "of 24 fruit";
  EXPECT_LT(with_sum / 3, 5.0);
  EXPECT_GT(without_sum / 3, 8.0);
  EXPECT_LT(with_sum, 0.5 * without_sum);
}

// A diffuse frame has no dark side: nothing is completed, and the bar holds.
TEST(HardLightDetection, DiffuseTableNeedsNoCompletion) {
  const sim::Scene s = scene("static_table");
  ASSERT_FALSE(s.lighting.hard_light.has_value());
  for (std::uint32_t seed = 1; seed <= 3; ++seed) {
    const SimFrame frame = look_frame(s, seed, 0.0);
    ChromaStats stats;
    detect_chroma(frame.bgr, sim_config().vision.chroma, &stats);
    EXPECT_EQ(stats.completed, 0) << "seed " << seed;
    expect_within_bar(detect_and_score(frame, sim_config().vision), "static_table seed " + std::to_string(seed));
  }
}

}  // namespace
}  // namespace softpick
