// Dry-run overlay. The detections reuse the operator overlay of `softpick detect`
// (annotate_detections) so both tools look alike; on top: the track id of each
// detection (yellow) and the planned grasp — fruit now (cyan circle), predicted
// intercept (red cross) and grasp point (red circle) joined by a line, so the
// belt prediction can be judged by eye against where the fruit really is later.
#include "cell/dry_run_annotate.hpp"

#include <fmt/format.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "softpick/core/errors.hpp"
#include "softpick/vision/detection.hpp"

namespace softpick::detail {
namespace {

void outlined_text(cv::Mat& bgr, const std::string& text, cv::Point at, const cv::Scalar& colour) {
  cv::putText(bgr, text, at, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
  cv::putText(bgr, text, at, cv::FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv::LINE_AA);
}

// Pixel of a base-frame point, or nullopt when it is behind the camera or the
// projection is meaningless (distortion far outside the field of view).
std::optional<cv::Point> pixel_of(const Eigen::Vector3d& p_base_m, const Eigen::Isometry3d& T_base_flange,
                                  const FruitLocalizer& localizer) {
  const Eigen::Vector3d p_camera = (T_base_flange * localizer.T_flange_camera()).inverse() * p_base_m;
  if (!(p_camera.z() > 1e-6)) return std::nullopt;
  Eigen::Vector2d px;
  try {
    px = localizer.camera().project(p_camera);
  } catch (const GeometryError&) {
    return std::nullopt;
  }
  if (!std::isfinite(px.x()) || !std::isfinite(px.y()) || std::abs(px.x()) > 1e5 || std::abs(px.y()) > 1e5)
    return std::nullopt;
  return cv::Point(static_cast<int>(std::lround(px.x())), static_cast<int>(std::lround(px.y())));
}

}  // namespace

void annotate_dry_run_frame(cv::Mat& bgr, const FrameResult& result, const FruitLocalizer& localizer,
                            std::uint64_t frame_index) {
  annotate_detections(bgr, result.detections);
  const cv::Scalar yellow(0, 255, 255), cyan(255, 255, 0), red(0, 0, 255), white(255, 255, 255);
  for (std::size_t i = 0; i < result.detections.size(); ++i) {
    const auto& d = result.detections[i];
    const int track = i < result.track_ids.size() ? result.track_ids[i] : 0;
    const std::string label = track > 0 ? fmt::format("#{}", track) : std::string("no track");
    outlined_text(bgr, label, cv::Point(static_cast<int>(d.u_px) + 8, static_cast<int>(d.v_px) + 14), yellow);
  }
  std::string headline = fmt::format("frame {}  t {:.3f} s  {} fruit", frame_index, result.robot_time_s,
                                     result.detections.size());
  if (result.plan) {
    const GraspPlan& p = *result.plan;
    const auto now = pixel_of(p.fruit_at_plan_m, result.T_base_flange, localizer);
    const auto intercept = pixel_of(p.fruit_at_intercept_m, result.T_base_flange, localizer);
    const auto grasp = pixel_of(p.grasp_point_m, result.T_base_flange, localizer);
    if (now) cv::circle(bgr, *now, 10, cyan, 1, cv::LINE_AA);
    if (now && intercept) cv::line(bgr, *now, *intercept, red, 1, cv::LINE_AA);
    if (intercept) cv::drawMarker(bgr, *intercept, red, cv::MARKER_CROSS, 14, 2, cv::LINE_AA);
    if (grasp) cv::circle(bgr, *grasp, 6, red, 2, cv::LINE_AA);
    headline += fmt::format("  plan #{}: intercept {:+.2f} s at ({:.3f}, {:.3f}) m", p.track_id,
                            p.intercept_time_s - p.plan_time_s, p.fruit_at_intercept_m.x(),
                            p.fruit_at_intercept_m.y());
  } else if (!result.rejections.empty()) {
    headline += fmt::format("  no plan ({} rejected)", result.rejections.size());
  }
  outlined_text(bgr, headline, cv::Point(8, 18), white);
}

}  // namespace softpick::detail
