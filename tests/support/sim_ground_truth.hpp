#pragma once
// Detection against the simulated cell's ground truth: a frame rendered with the
// renderer's fruit-id mask, each fruit's true silhouette taken from it (centroid
// and equivalent diameter, as the renderer tests measure it), and a detector's
// output scored against them. Header-only: it needs the sim part, which only
// some test binaries link (tests/sim, tests/cli, tests/cell).
#include <fmt/format.h>

#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "softpick/sim/renderer.hpp"
#include "softpick/sim/world.hpp"
#include "softpick/vision/detection.hpp"

namespace softpick::testing {

/// A fruit's silhouette in a frame, from the renderer's truth mask.
struct TrueSilhouette {
  std::uint64_t id = 0;
  std::string type;
  cv::Point2d centroid_px;
  double diameter_px = 0;       ///< equivalent diameter √(4·area/π)
  bool cut_by_border = false;   ///< touches the image border: its centroid is not the fruit's
};

struct SimFrame {
  cv::Mat bgr;
  cv::Mat fruit_id;  ///< CV_32S, the renderer's truth: fruit id per pixel, 0 = none
  std::vector<TrueSilhouette> fruit;
};

/// The frame `renderer` sees from T_base_flange at t_s (the world is advanced to
/// it: successive calls go forward in time), with every visible fruit's true silhouette.
inline SimFrame render_sim_frame(sim::Renderer& renderer, sim::World& world, const Eigen::Isometry3d& T_base_flange,
                                 double t_s) {
  if (t_s > world.time_s()) world.advance_to(t_s);
  sim::RenderTruth truth;
  SimFrame frame;
  frame.bgr = renderer.render(world, T_base_flange, t_s, 0, &truth);
  frame.fruit_id = truth.fruit_id;
  for (const sim::Fruit& f : world.fruits()) {
    const cv::Mat mask = truth.fruit_id == static_cast<int>(f.id);
    const cv::Moments m = cv::moments(mask, true);
    if (m.m00 < 50) continue;  // out of view, or a sliver at the border
    const cv::Rect box = cv::boundingRect(mask);
    TrueSilhouette t;
    t.id = f.id;
    t.type = f.type;
    t.centroid_px = {m.m10 / m.m00, m.m01 / m.m00};
    t.diameter_px = std::sqrt(4.0 * m.m00 / std::numbers::pi);
    t.cut_by_border = box.x <= 1 || box.y <= 1 || box.br().x >= mask.cols - 1 || box.br().y >= mask.rows - 1;
    frame.fruit.push_back(t);
  }
  return frame;
}

/// The same in `scene` built with `seed` (world and renderer).
inline SimFrame render_sim_frame(const sim::Scene& scene, std::uint32_t seed, const Eigen::Isometry3d& T_base_flange,
                                 double t_s) {
  sim::World world(scene, seed);
  sim::Renderer renderer(scene, seed);
  return render_sim_frame(renderer, world, T_base_flange, t_s);
}

struct DetectionScore {
  int judged = 0;                ///< true fruit not cut by the border
  int missed = 0;                ///< judged fruit with no detection within half their diameter
  int spurious = 0;              ///< detections on no fruit at all
  double worst_error_pct = 0;    ///< centroid error over the true diameter, worst judged fruit
  double mean_error_pct = 0;
  double worst_diameter_error_pct = 0;  ///< |measured − true diameter| / true diameter, worst
  std::string report;            ///< one line per judged fruit, for failure messages
};

/// Each judged fruit against its nearest detection; detections whose centroid
/// lies on no fruit and near no true centroid are spurious.
inline DetectionScore score_detections(const SimFrame& frame, const std::vector<DetectedFruit>& found) {
  DetectionScore s;
  std::vector<bool> matched(found.size(), false);
  double sum = 0;
  for (const TrueSilhouette& t : frame.fruit) {
    int best = -1;
    double best_px = 1e300;
    for (std::size_t j = 0; j < found.size(); ++j) {
      const double d = std::hypot(found[j].u_px - t.centroid_px.x, found[j].v_px - t.centroid_px.y);
      if (d < best_px) best_px = d, best = static_cast<int>(j);
    }
    if (best >= 0 && best_px < 0.5 * t.diameter_px) matched[static_cast<std::size_t>(best)] = true;
    if (t.cut_by_border) continue;
    ++s.judged;
    if (best < 0 || best_px >= 0.5 * t.diameter_px) {
      ++s.missed;
      s.report += fmt::format("  {} {} at ({:.1f}, {:.1f}), {:.1f} px across: not found\n", t.type, t.id,
                              t.centroid_px.x, t.centroid_px.y, t.diameter_px);
      continue;
    }
    const double pct = 100.0 * best_px / t.diameter_px;
    const double measured_px = found[static_cast<std::size_t>(best)].diameter_px;
    const double d_pct = 100.0 * std::abs(measured_px - t.diameter_px) / t.diameter_px;
    s.worst_error_pct = std::max(s.worst_error_pct, pct);
    s.worst_diameter_error_pct = std::max(s.worst_diameter_error_pct, d_pct);
    sum += pct;
    s.report += fmt::format("  {} {} at ({:.1f}, {:.1f}), {:.1f} px across: centroid {:.2f} px off ({:.2f} %), "
                            "diameter {:.1f} px\n", t.type, t.id, t.centroid_px.x, t.centroid_px.y, t.diameter_px,
                            best_px, pct, measured_px);
  }
  if (s.judged > s.missed) s.mean_error_pct = sum / (s.judged - s.missed);
  for (std::size_t j = 0; j < found.size(); ++j) {
    if (matched[j]) continue;
    const cv::Point p(static_cast<int>(std::lround(found[j].u_px)), static_cast<int>(std::lround(found[j].v_px)));
    const bool on_fruit = cv::Rect(0, 0, frame.fruit_id.cols, frame.fruit_id.rows).contains(p) &&
                          frame.fruit_id.at<std::int32_t>(p) != 0;
    if (on_fruit) continue;
    ++s.spurious;
    s.report += fmt::format("  spurious detection at ({:.1f}, {:.1f}), {:.1f} px across\n", found[j].u_px,
                            found[j].v_px, found[j].diameter_px);
  }
  return s;
}

}  // namespace softpick::testing
