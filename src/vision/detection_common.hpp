#pragma once
// Private helpers shared by the detectors (not part of the public API).
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "softpick/vision/detection.hpp"

namespace softpick::detail {

/// Throws InputError unless `bgr` is a non-empty CV_8UC3 image; `who` names the caller.
void require_bgr8(const cv::Mat& bgr, const char* who);

/// Throws InputError unless `k` is odd and ≥ 1; `name` is the parameter's name.
void require_odd_kernel(int k, const char* who, const char* name);

/// Solidity of a contour: area / convex-hull area, in [0, 1] (0 for degenerate ones).
double solidity(const std::vector<cv::Point>& contour);

/// Largest external contour of a binary mask, shifted by `offset`; empty if none.
/// `approximation` is findContours' (CHAIN_APPROX_NONE: every outline pixel).
std::vector<cv::Point> largest_contour(const cv::Mat& mask8, cv::Point offset, int approximation = cv::CHAIN_APPROX_SIMPLE);

/// Area [px] and bounding box of every label of an 8-connected label image (CV_32S,
/// labels 0..n-1, 0 = background); index 0 is left empty. OpenCV 4.6's
/// connectedComponentsWithStats costs ~10× its labelling alone (2 ms on 640×480),
/// so the detectors label with connectedComponents and count here.
struct LabelStats {
  int area = 0;
  cv::Rect box;
};
/// `foreground` (CV_8U, same size, non-zero exactly where labels are) lets the scan
/// skip background 8 bytes at a time instead of reading 4-byte labels.
void label_stats(const cv::Mat& labels, const cv::Mat& foreground, int n, std::vector<LabelStats>& out);

/// Equivalent diameter sqrt(4·area/π) [px].
double equivalent_diameter_px(double area_px);

}  // namespace softpick::detail
