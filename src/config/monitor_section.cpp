#include "monitor_section.hpp"

#include <fmt/format.h>

#include <cmath>

namespace softpick::config_detail {

MonitorConfig read_monitor(const YamlMap& m) {
  MonitorConfig c;
  c.enabled = m.boolean_or("enabled", false);
  const std::string source = m.choice_or("source", "sim", {"sim", "cameras", "folders"});
  c.source = source == "sim" ? StereoSourceKind::sim : source == "cameras" ? StereoSourceKind::cameras
                                                                              : StereoSourceKind::folders;
  if (c.source == StereoSourceKind::folders) {
    c.left = m.path("left").string();
    c.right = m.path("right").string();
  } else if (c.source == StereoSourceKind::cameras) {
    c.left = m.string("left");
    c.right = m.string("right");
  }
  c.rectified = m.boolean_or("rectified", false);
  if (m.has("stereo_file")) c.stereo_file = m.path("stereo_file");
  if (c.rectified) {
    if (!c.stereo_file.empty())
      m.fail("rectified", "give either stereo_file (a calibrated pair) or rectified: true with focal_px and "
                          "baseline_m, not both");
    c.focal_px = m.number("focal_px", 1e-3, 1e6);
    c.baseline_m = m.number("baseline_m", 1e-4, 10);
    c.cx_offset_px = m.number_or("cx_offset_px", 0.0, -1e4, 1e4);
    c.width_px = m.integer_or("width_px", c.width_px, 16, 16384);
    c.height_px = m.integer_or("height_px", c.height_px, 16, 16384);
  } else if (c.enabled && c.stereo_file.empty()) {
    m.fail("stereo_file", "expected the stereo calibration file (softpick calibrate stereo), or rectified: true "
                          "with focal_px and baseline_m for an already-rectified pair");
  }
  if (m.has("hand_stereo_file")) c.hand_stereo_file = m.path("hand_stereo_file");
  else if (c.enabled)
    m.fail("hand_stereo_file", "expected the hand-to-stereo calibration file (T_gripper_rect)");
  if (m.has("roi_px")) {
    const auto v = m.numbers("roi_px", 4);
    for (std::size_t i = 0; i < 4; ++i) {
      // Whole pixels within the largest image side; checked before the cast, which
      // is undefined behaviour for a value beyond int (1e10).
      if (v[i] != std::floor(v[i]) || std::fabs(v[i]) > 65536.0)
        m.fail("roi_px", fmt::format("expected [x, y, width, height] in whole pixels (at most 65536), got {} as "
                                     "element {}",
                                     v[i], i));
      c.roi_px[i] = static_cast<int>(v[i]);
    }
    if (c.roi_px[2] <= 0 || c.roi_px[3] <= 0 || c.roi_px[0] < 0 || c.roi_px[1] < 0)
      m.fail("roi_px", fmt::format("expected [x, y, width, height] with x, y ≥ 0 and a positive size, got [{}, {}, "
                                   "{}, {}]",
                                   c.roi_px[0], c.roi_px[1], c.roi_px[2], c.roi_px[3]));
  }
  c.ease_at_mm = m.number_or("ease_at_mm", c.ease_at_mm, 0.01, 100);
  c.abort_at_mm = m.number_or("abort_at_mm", c.abort_at_mm, 0.01, 100);
  if (c.abort_at_mm <= c.ease_at_mm)
    m.fail("abort_at_mm", fmt::format("must exceed ease_at_mm ({} mm), got {} mm", c.ease_at_mm, c.abort_at_mm));
  c.min_ease_interval_s = m.number_or("min_ease_interval_s", c.min_ease_interval_s, 0.0, 10);
  c.ease_vent_s = m.number_or("ease_vent_s", c.ease_vent_s, 0.001, 0.5);
  c.matcher = m.choice_or("matcher", c.matcher, {"bm", "sgbm"});
  c.min_disparity_px = m.integer_or("min_disparity_px", c.min_disparity_px, -1024, 1024);
  c.num_disparities_px = m.integer_or("num_disparities_px", c.num_disparities_px, 16, 1024);
  if (c.num_disparities_px % 16 != 0)
    m.fail("num_disparities_px", fmt::format("must be a multiple of 16, got {}", c.num_disparities_px));
  c.block_size_px = m.integer_or("block_size_px", c.block_size_px, 5, 255);
  if (c.block_size_px % 2 == 0) m.fail("block_size_px", fmt::format("must be odd, got {}", c.block_size_px));
  c.grid_step_px = m.integer_or("grid_step_px", c.grid_step_px, 1, 100);
  if (m.has("measures_file")) c.measures_file = m.path("measures_file");
  m.finish();
  return c;
}

}  // namespace softpick::config_detail
