#pragma once
// The monitor tests' shared setup: the synthetic rig at the two working sizes
// (320 × 240 with f = 400 px, 640 × 480 with f = 800 px; 60 mm baseline; fruit
// 0.25 m away), and the options a grasp of it would use.
#include <cmath>
#include <opencv2/core.hpp>

#include "softpick/monitor/deformation_monitor.hpp"
#include "support/synthetic_stereo.hpp"

namespace softpick::monitor::test {

inline softpick::testing::StereoSceneParams rig(int width_px) {
  softpick::testing::StereoSceneParams p;
  p.width_px = width_px;
  p.height_px = width_px * 3 / 4;
  p.focal_px = 400.0 * width_px / 320;
  return p;
}

inline StereoRectifier rectifier_of(const softpick::testing::SyntheticStereo& s) {
  return rectified_input(s.focal_px, s.baseline_m, s.left.size());
}

/// The search range of a fruit 0.19 to 0.30 m from the left camera, of which the
/// matcher searches twice the depth span of a 70 mm fruit at 0.25 m, placed by the
/// masks.
inline DisparityOptions disparity_for(const RectifiedStereo& g) {
  DisparityOptions d;
  d.min_disparity_px = static_cast<int>(std::floor(g.disparity_px(0.30)));
  const int hi = static_cast<int>(std::ceil(g.disparity_px(0.19)));
  d.num_disparities_px = (hi - d.min_disparity_px + 16) / 16 * 16;
  const double span = g.disparity_px(0.25 - 0.035) - g.disparity_px(0.25);
  d.search_px = static_cast<int>(std::ceil(2 * span / 16)) * 16;
  return d;
}

inline MonitorOptions options_for(const softpick::testing::SyntheticStereo& s) {
  MonitorOptions o;
  o.T_gripper_rect = s.T_object_camera;
  o.disparity = disparity_for(rectifier_of(s).geometry);
  o.mesh.step_px = s.left.cols / 64;
  return o;
}

/// The centre half of the fruit's box: where a detector's region would put it.
inline cv::Rect learning_region(const softpick::testing::SyntheticStereo& s) {
  const cv::Rect b = s.fruit_box;
  return {b.x + b.width / 4, b.y + b.height / 4, b.width / 2, b.height / 2};
}

}  // namespace softpick::monitor::test
