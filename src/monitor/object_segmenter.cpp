#include "softpick/monitor/object_segmenter.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "softpick/core/errors.hpp"

namespace softpick::monitor {
namespace {

void check_options(const SegmenterOptions& o) {
  if (o.bins < 2 || o.bins > 256) throw InputError(fmt::format("segmenter: bins must be 2 to 256, got {}", o.bins));
  if (!(o.back_projection_threshold > 0 && o.back_projection_threshold < 1))
    throw InputError(
        fmt::format("segmenter: back_projection_threshold must be in (0, 1), got {}", o.back_projection_threshold));
  if (!(o.min_blob_fraction >= 0 && o.min_blob_fraction < 1))
    throw InputError(fmt::format("segmenter: min_blob_fraction must be in [0, 1), got {}", o.min_blob_fraction));
  if (!(o.max_blob_distance > 0) || !std::isfinite(o.max_blob_distance))
    throw InputError(fmt::format("segmenter: max_blob_distance must be a positive number, got {}", o.max_blob_distance));
  if (!(o.search_margin >= 0) || !std::isfinite(o.search_margin))
    throw InputError(fmt::format("segmenter: search_margin must be ≥ 0, got {}", o.search_margin));
  if (!(o.min_brightness >= 0 && o.min_brightness < 255))
    throw InputError(fmt::format("segmenter: min_brightness must be in [0, 255), got {}", o.min_brightness));
}

void check_image(const cv::Mat& bgr, const char* what) {
  if (bgr.empty() || bgr.type() != CV_8UC3)
    throw InputError(fmt::format("segmenter: {} must be an 8-bit BGR image, got {}×{} of type {}", what, bgr.cols,
                                 bgr.rows, cv::typeToString(bgr.type())));
}

}  // namespace

/// Fixed-point reciprocals so a pixel's chromaticity bin costs two multiplications:
/// bin(c) = (c · recip[sum]) >> 16 ≈ floor(bins · c / sum).
struct BinTable {
  std::array<std::uint32_t, 766> recip{};
  int bins = 0;
  int min_sum = 0;
  explicit BinTable(int b, double min_brightness) : bins(b) {
    min_sum = std::max(1, static_cast<int>(std::ceil(3 * min_brightness)));
    for (int s = 1; s < 766; ++s)
      recip[static_cast<std::size_t>(s)] = static_cast<std::uint32_t>((static_cast<std::uint64_t>(b) << 16) / s);
  }
  /// Histogram cell index of a pixel, or −1 when it is too dark to have a colour.
  int cell(const uchar* bgr) const {
    const int sum = bgr[0] + bgr[1] + bgr[2];
    if (sum < min_sum) return -1;
    const std::uint32_t k = recip[static_cast<std::size_t>(sum)];
    const int r = std::min(bins - 1, static_cast<int>((bgr[2] * k) >> 16));
    const int g = std::min(bins - 1, static_cast<int>((bgr[1] * k) >> 16));
    return r * bins + g;
  }
};

namespace {

// Per-thread scratch buffers: segment() is const and called every frame for both
// cameras; these keep it free of allocations once warm.
struct Scratch {
  cv::Mat colour_mask, opened, half, labels, stats, centroids, fill, solid;
  std::vector<uchar> keep;
};
Scratch& scratch() {
  thread_local Scratch s;
  return s;
}

}  // namespace

ObjectSegmenter::ObjectSegmenter(const cv::Mat& bgr, const cv::Rect& roi, const SegmenterOptions& options)
    : options_(options) {
  check_options(options);
  check_image(bgr, "the learning frame");
  const cv::Rect frame(0, 0, bgr.cols, bgr.rows);
  if (roi.width <= 0 || roi.height <= 0 || (roi & frame) != roi)
    throw InputError(fmt::format("segmenter: region ({}, {}) {}×{} px is empty or not inside the {}×{} px image",
                                 roi.x, roi.y, roi.width, roi.height, bgr.cols, bgr.rows));
  table_ = std::make_shared<const BinTable>(options.bins, options.min_brightness);
  const BinTable& table = *table_;
  // Pixels weighted by an Epanechnikov kernel over the ellipse inscribed in the
  // region (as mean-shift trackers do): a region drawn loosely around a round fruit
  // has background and fingers in its corners and edges, where the weight is low.
  cv::Mat hist = cv::Mat::zeros(options.bins, options.bins, CV_32F);
  const double cx = roi.x + (roi.width - 1) / 2.0, cy = roi.y + (roi.height - 1) / 2.0;
  const double ax = roi.width / 2.0, ay = roi.height / 2.0;
  double total = 0;
  for (int y = roi.y; y < roi.y + roi.height; ++y) {
    const uchar* row = bgr.ptr<uchar>(y);
    for (int x = roi.x; x < roi.x + roi.width; ++x) {
      const double dx = (x - cx) / ax, dy = (y - cy) / ay;
      const double w = 1.0 - (dx * dx + dy * dy);
      if (w <= 0) continue;
      const int cell = table.cell(row + 3 * x);
      if (cell < 0) continue;
      hist.ptr<float>()[cell] += static_cast<float>(w);
      total += w;
    }
  }
  if (total <= 0)
    throw InputError(fmt::format("segmenter: region ({}, {}) {}×{} px holds no pixel brighter than {} to learn from",
                                 roi.x, roi.y, roi.width, roi.height, options.min_brightness));
  // A little smoothing across bins: the learning region never shows every shade
  // the object takes on (the other camera, the dent's shading), and a colour one
  // bin away from the learned ones is still the object's.
  cv::GaussianBlur(hist, hist, cv::Size(3, 3), 0.7, 0.7, cv::BORDER_CONSTANT);
  double peak = 0;
  cv::minMaxLoc(hist, nullptr, &peak);
  hist /= peak;
  histogram_ = hist;
  // The histogram thresholded once: a lookup of "is this chromaticity the object's".
  // Padded by one row and column (a pure red or green pixel's bin is `bins`), which
  // repeat the last bin.
  const int side = options.bins + 1;
  is_object_.assign(static_cast<std::size_t>(side * side), 0);
  for (int r = 0; r < side; ++r)
    for (int g = 0; g < side; ++g)
      is_object_[static_cast<std::size_t>(r * side + g)] =
          histogram_.at<float>(std::min(r, options.bins - 1), std::min(g, options.bins - 1)) >=
                  options.back_projection_threshold
              ? 255
              : 0;
  // The object's area as seen when learning: the region's pixels of its colour.
  for (int y = roi.y; y < roi.y + roi.height; ++y) {
    const uchar* row = bgr.ptr<uchar>(y);
    for (int x = roi.x; x < roi.x + roi.width; ++x) {
      const int cell = table.cell(row + 3 * x);
      if (cell >= 0 && histogram_.ptr<float>()[cell] >= options.back_projection_threshold) learned_area_px_ += 1;
    }
  }
}

cv::Mat ObjectSegmenter::segment(const cv::Mat& bgr, cv::Rect& hint) const {
  cv::Mat mask;
  segment(bgr, hint, mask);
  return mask;
}

void ObjectSegmenter::segment(const cv::Mat& bgr, cv::Rect& hint, cv::Mat& mask) const {
  check_image(bgr, "the frame");
  mask.create(bgr.size(), CV_8U);
  mask.setTo(0);
  const cv::Rect frame(0, 0, bgr.cols, bgr.rows);
  const cv::Rect h = hint & frame;
  if (h.area() == 0) {
    find(bgr, frame, frame, mask, hint);
    return;
  }
  // The object moves little between frames (the cameras ride on the gripper that
  // holds it): look around the hint first, the whole frame only when it is not there.
  const int mx = static_cast<int>(std::ceil(options_.search_margin * h.width));
  const int my = static_cast<int>(std::ceil(options_.search_margin * h.height));
  const cv::Rect window = cv::Rect(h.x - mx, h.y - my, h.width + 2 * mx, h.height + 2 * my) & frame;
  if (find(bgr, window, h, mask, hint) || window == frame) return;
  mask.setTo(0);
  find(bgr, frame, h, mask, hint);
}

bool ObjectSegmenter::find(const cv::Mat& bgr, const cv::Rect& window, const cv::Rect& h, cv::Mat& mask,
                           cv::Rect& hint) const {
  const bool has_hint = h.area() > 0 && h != cv::Rect(0, 0, bgr.cols, bgr.rows);
  const double max_distance =
      has_hint ? options_.max_blob_distance * std::hypot(h.width, h.height) : std::numeric_limits<double>::infinity();
  const cv::Point2d centre(h.x + (h.width - 1) / 2.0, h.y + (h.height - 1) / 2.0);

  Scratch& s = scratch();
  const BinTable& table = *table_;
  // Back-projection, thresholded: per pixel a sum, two multiplications and two
  // lookups, no branch (the padded table needs no clamp, dark pixels are masked).
  const int side = options_.bins + 1;
  const std::uint32_t* recip = table.recip.data();
  const uchar* lut = is_object_.data();
  const int min_sum = table.min_sum;
  s.colour_mask.create(window.size(), CV_8U);
  for (int y = 0; y < window.height; ++y) {
    const uchar* src = bgr.ptr<uchar>(window.y + y) + 3 * window.x;
    uchar* dst = s.colour_mask.ptr<uchar>(y);
    for (int x = 0; x < window.width; ++x, src += 3) {
      const int sum = src[0] + src[1] + src[2];
      const std::uint32_t k = recip[sum];
      const int r = static_cast<int>((src[2] * k) >> 16), g = static_cast<int>((src[1] * k) >> 16);
      const uchar v = lut[r * side + g];
      dst[x] = sum >= min_sum ? v : 0;
    }
  }
  // Opening removes isolated pixels of the right colour (noise, texture) that would
  // otherwise be blobs of their own.
  static const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, {3, 3});
  cv::morphologyEx(s.colour_mask, s.opened, cv::MORPH_OPEN, kernel);
  // Blob analysis at half resolution, on 2 × 2 cells holding any object pixel: a
  // quarter of the labelling work (the costliest step), and a pore smaller than a
  // cell cannot split the object. The mask's outline is then exact to a pixel.
  const cv::Size half((window.width + 1) / 2, (window.height + 1) / 2);
  s.half.create(half, CV_8U);
  for (int y = 0; y < half.height; ++y) {
    const uchar* r0 = s.opened.ptr<uchar>(2 * y);
    const uchar* r1 = s.opened.ptr<uchar>(std::min(2 * y + 1, window.height - 1));
    uchar* dst = s.half.ptr<uchar>(y);
    for (int x = 0; x < half.width; ++x) {
      const int x1 = std::min(2 * x + 1, window.width - 1);
      dst[x] = r0[2 * x] | r0[x1] | r1[2 * x] | r1[x1];
    }
  }
  const int n = cv::connectedComponentsWithStats(s.half, s.labels, s.stats, s.centroids, 8, CV_32S);

  const double min_area = options_.min_blob_fraction * learned_area_px_;
  auto passes = [&](int i, double& cx, double& cy) {
    const double area = 4.0 * s.stats.at<int>(i, cv::CC_STAT_AREA);
    cx = 2 * s.centroids.at<double>(i, 0) + 0.5 + window.x;
    cy = 2 * s.centroids.at<double>(i, 1) + 0.5 + window.y;
    return area >= min_area && std::hypot(cx - centre.x, cy - centre.y) <= max_distance;
  };
  int best = 0, best_area = 0;
  for (int i = 1; i < n; ++i) {
    double cx = 0, cy = 0;
    if (!passes(i, cx, cy)) continue;
    const int area = s.stats.at<int>(i, cv::CC_STAT_AREA);
    if (area > best_area) {
      best_area = area;
      best = i;
    }
  }
  if (best == 0) return false;  // not found: empty mask, hint kept
  // The object may be cut in pieces by an occluder (a finger across it): other
  // passing blobs whose centre lies in the region belong to it too.
  s.keep.assign(static_cast<std::size_t>(n), 0);
  s.keep[static_cast<std::size_t>(best)] = 255;
  auto box_of = [&](int i) {
    return cv::Rect(s.stats.at<int>(i, cv::CC_STAT_LEFT), s.stats.at<int>(i, cv::CC_STAT_TOP),
                    s.stats.at<int>(i, cv::CC_STAT_WIDTH), s.stats.at<int>(i, cv::CC_STAT_HEIGHT));
  };
  cv::Rect cells = box_of(best);
  for (int i = 1; i < n; ++i) {
    double cx = 0, cy = 0;
    if (i == best || !passes(i, cx, cy) || !has_hint || !h.contains(cv::Point(cvRound(cx), cvRound(cy)))) continue;
    s.keep[static_cast<std::size_t>(i)] = 255;
    cells |= box_of(i);
  }
  // A blob cut by the window's edge (not the frame's) is only part of the object:
  // the caller searches the whole frame instead.
  const bool cut = (cells.x == 0 && window.x > 0) || (cells.y == 0 && window.y > 0) ||
                   (cells.br().x == half.width && window.br().x < bgr.cols) ||
                   (cells.br().y == half.height && window.br().y < bgr.rows);
  if (cut) return false;
  // Holes in the blob (dark pores, a highlight, a speck of another colour) are the
  // object too: the background reachable from outside the blob's box is not, the
  // rest is. A finger biting into the outline stays outside.
  s.fill.create(cells.height + 2, cells.width + 2, CV_8U);
  s.fill.setTo(255);
  for (int y = 0; y < cells.height; ++y) {
    const int* lab = s.labels.ptr<int>(cells.y + y) + cells.x;
    uchar* f = s.fill.ptr<uchar>(y + 1) + 1;
    for (int x = 0; x < cells.width; ++x) f[x] = s.keep[static_cast<std::size_t>(lab[x])] != 0 ? 0 : 255;
  }
  cv::floodFill(s.fill, cv::Point(0, 0), cv::Scalar(0), nullptr, cv::Scalar(), cv::Scalar(), 4);
  // Full resolution: every pixel of a hole cell; of a kept cell on the outline its
  // object pixels (the outline stays exact to the pixel); of a kept cell inside,
  // every pixel (pores smaller than a cell are filled too).
  s.solid.create(cells.height + 2, cells.width + 2, CV_8U);
  s.solid.setTo(0);
  for (int y = 0; y < cells.height; ++y) {
    const int* lab = s.labels.ptr<int>(cells.y + y) + cells.x;
    const uchar* f = s.fill.ptr<uchar>(y + 1) + 1;
    uchar* so = s.solid.ptr<uchar>(y + 1) + 1;
    for (int x = 0; x < cells.width; ++x) so[x] = f[x] | s.keep[static_cast<std::size_t>(lab[x])];
  }
  const cv::Rect box = cv::Rect(2 * cells.x, 2 * cells.y, 2 * cells.width, 2 * cells.height) &
                       cv::Rect(0, 0, window.width, window.height);
  for (int y = box.y; y < box.br().y; ++y) {
    const int cy = y / 2 - cells.y + 1;  // row in fill / solid
    const int* lab = s.labels.ptr<int>(y / 2);
    const uchar* f = s.fill.ptr<uchar>(cy) - cells.x + 1;
    const uchar* up = s.solid.ptr<uchar>(cy - 1) - cells.x + 1;
    const uchar* mid = s.solid.ptr<uchar>(cy) - cells.x + 1;
    const uchar* down = s.solid.ptr<uchar>(cy + 1) - cells.x + 1;
    const uchar* o = s.opened.ptr<uchar>(y);
    uchar* dst = mask.ptr<uchar>(window.y + y) + window.x;
    for (int x = box.x; x < box.br().x; ++x) {
      const int c = x / 2;
      const uchar kept = s.keep[static_cast<std::size_t>(lab[c])];
      const uchar inside = up[c] & down[c] & mid[c - 1] & mid[c + 1];
      dst[x] = f[c] | (kept & (o[x] | inside));
    }
  }
  hint = cv::Rect(box.x + window.x, box.y + window.y, box.width, box.height);
  return true;
}

}  // namespace softpick::monitor
