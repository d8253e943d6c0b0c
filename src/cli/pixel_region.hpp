#pragma once
// "x,y,w,h" on the command line → a pixel rectangle (the object's region of the
// monitor, the pattern's of the hand-to-stereo calibration).
#include <opencv2/core.hpp>
#include <string>

namespace softpick::cli {

/// Throws InputError naming the option and the text unless it is four integers
/// with x, y ≥ 0 and a positive size.
cv::Rect parse_pixel_region(const std::string& text, const std::string& option);

}  // namespace softpick::cli
