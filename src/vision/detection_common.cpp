#include "vision/detection_common.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>

#include "softpick/core/errors.hpp"

namespace softpick::detail {

void require_bgr8(const cv::Mat& bgr, const char* who) {
  if (bgr.empty() || bgr.type() != CV_8UC3) {
    throw InputError(fmt::format("{}: expected a non-empty 8-bit BGR image (CV_8UC3), got {}x{} type {}",
                                 who, bgr.cols, bgr.rows, cv::typeToString(bgr.type())));
  }
}

void require_odd_kernel(int k, const char* who, const char* name) {
  if (k < 1 || k % 2 == 0) {
    throw InputError(fmt::format("{}: {} must be odd and >= 1, got {}", who, name, k));
  }
}

double solidity(const std::vector<cv::Point>& contour) {
  if (contour.size() < 3) return 0.0;
  std::vector<cv::Point> hull;
  cv::convexHull(contour, hull);
  const double hull_area = cv::contourArea(hull);
  if (hull_area <= 0) return 0.0;
  return std::clamp(cv::contourArea(contour) / hull_area, 0.0, 1.0);
}

std::vector<cv::Point> largest_contour(const cv::Mat& mask8, cv::Point offset, int approximation) {
  thread_local std::vector<std::vector<cv::Point>> contours;
  contours.clear();
  cv::findContours(mask8, contours, cv::RETR_EXTERNAL, approximation, offset);
  if (contours.empty()) return {};
  auto best = std::max_element(contours.begin(), contours.end(), [](const auto& a, const auto& b) {
    return std::abs(cv::contourArea(a)) < std::abs(cv::contourArea(b));
  });
  return *best;
}

void label_stats(const cv::Mat& labels, const cv::Mat& foreground, int n, std::vector<LabelStats>& out) {
  CV_Assert(labels.type() == CV_32S && foreground.type() == CV_8U && labels.size() == foreground.size());
  out.assign(std::max(n, 0), LabelStats{});
  thread_local std::vector<int> x0, x1, y0, y1;
  x0.assign(out.size(), labels.cols);
  x1.assign(out.size(), -1);
  y0.assign(out.size(), labels.rows);
  y1.assign(out.size(), -1);
  for (int y = 0; y < labels.rows; ++y) {
    const int* row = labels.ptr<int>(y);
    const uchar* fg = foreground.ptr<uchar>(y);
    int x = 0;
    while (x < labels.cols) {
      if (x + 8 <= labels.cols) {
        std::uint64_t word;
        std::memcpy(&word, fg + x, sizeof word);
        if (word == 0) {
          x += 8;
          continue;
        }
      }
      const int l = row[x];
      if (l > 0) {
        ++out[l].area;
        x0[l] = std::min(x0[l], x);
        x1[l] = std::max(x1[l], x);
        y0[l] = std::min(y0[l], y);
        y1[l] = std::max(y1[l], y);
      }
      ++x;
    }
  }
  for (std::size_t l = 1; l < out.size(); ++l) {
    if (out[l].area > 0) out[l].box = cv::Rect(cv::Point(x0[l], y0[l]), cv::Point(x1[l] + 1, y1[l] + 1));
  }
}

double equivalent_diameter_px(double area_px) { return std::sqrt(4.0 * area_px / std::numbers::pi); }

}  // namespace softpick::detail

namespace softpick {

DetectionMethod parse_detection_method(const std::string& name) {
  if (name == "threshold") return DetectionMethod::threshold;
  if (name == "chroma") return DetectionMethod::chroma;
  throw InputError(fmt::format("unknown detection method '{}' (allowed: threshold, chroma)", name));
}

std::string to_string(DetectionMethod m) {
  switch (m) {
    case DetectionMethod::threshold: return "threshold";
    case DetectionMethod::chroma: return "chroma";
  }
  return "unknown";
}

}  // namespace softpick
