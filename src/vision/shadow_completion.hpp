#pragma once
// Completing a fruit whose one side is dark (private to the chroma detector).
//
// Under a hard light the part of a fruit facing away from it, and the belt in its
// cast shadow, get only the ambient light. Whatever of the shadowed side is too
// dark to segment is missing from the fruit's pixels, and their centroid moves
// towards the light. The outline against lit background, though, is the fruit's
// true silhouette: an ellipse fitted to that part alone (a fruit seen from above
// is close to an ellipse; a circle where that part is too short for an ellipse)
// restores the rest, and the fruit is its pixels plus the ellipse. A fruit lit all round is left as it is.
#include <functional>
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

namespace softpick::detail {

struct ShadowCompletionParams {
  int lit_limit = 0;                 ///< R+G+B at or above which the background is lit
  double min_dark_fraction = 0.15;   ///< share of the outline against darkness needed to complete
  /// Whether a pixel's colour could be a fruit's (lit or shadowed): such a
  /// neighbour is no background to trust. Empty: none is.
  std::function<bool(const cv::Vec3b&)> fruit_coloured;
};

/// The ellipse completing a fruit (a circle when the lit outline spans too short
/// an arc to fix an ellipse), in full-image pixels, or nullopt when there is
/// nothing to complete (its outline borders lit background nearly all round, or
/// its pixels already fill the fitted ellipse) or no plausible ellipse (too little
/// lit outline, an elongated or oversized fit, pixels outside it).
/// `mask` (CV_8U, 0/255) holds the fruit's pixels; its pixel (0, 0) is image pixel
/// `offset`; `centroid` is its pixels' centroid and `outline` its outer contour,
/// every pixel (CHAIN_APPROX_NONE), both in image pixels. `bgr` is the frame the
/// mask was measured in.
std::optional<cv::RotatedRect> complete_shadowed_outline(const cv::Mat& bgr, const cv::Mat& mask, cv::Point offset,
                                                         cv::Point2d centroid, const std::vector<cv::Point>& outline,
                                                         const ShadowCompletionParams& params);

/// Sets to 255 every pixel of `mask8` (CV_8U; its pixel (0, 0) is image pixel
/// `offset`) whose centre lies inside ellipse `e` (image pixels).
void paint_ellipse(cv::Mat& mask8, cv::Point offset, const cv::RotatedRect& e);

}  // namespace softpick::detail
