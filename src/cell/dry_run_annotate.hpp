#pragma once
// Drawing of one dry-run frame: what the cell saw and what it would have done.
#include <cstdint>
#include <opencv2/core.hpp>

#include "softpick/cell/frame_pipeline.hpp"
#include "softpick/vision/fruit_localizer.hpp"

namespace softpick::detail {

/// Draws onto `bgr` (CV_8UC3): every detection (contour, centroid, diameter),
/// its track id, and for the planned grasp the fruit now, the predicted intercept
/// point and the grasp point, projected with the camera at the frame's capture pose.
void annotate_dry_run_frame(cv::Mat& bgr, const FrameResult& result, const FruitLocalizer& localizer,
                            std::uint64_t frame_index);

}  // namespace softpick::detail
