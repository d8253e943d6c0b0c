#include "softpick/monitor/surface_mesh.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "softpick/core/errors.hpp"

namespace softpick::monitor {
namespace {

constexpr int kMaxWindowPx = 15;

void check_options(const MeshOptions& o) {
  if (o.step_px < 1 || o.step_px > 256)
    throw InputError(fmt::format("mesh: step_px must be 1 to 256, got {}", o.step_px));
  if (o.window_px < 1 || o.window_px > kMaxWindowPx || o.window_px % 2 == 0)
    throw InputError(fmt::format("mesh: window_px must be odd, 1 to {}, got {}", kMaxWindowPx, o.window_px));
}

/// The x range [lo, hi] of a convex polygon on row y; false when the row misses it.
bool polygon_span(const std::vector<cv::Point>& poly, double y, double& lo, double& hi) {
  lo = 1e300;
  hi = -1e300;
  const std::size_t n = poly.size();
  for (std::size_t i = 0; i < n; ++i) {
    const cv::Point& p = poly[i];
    const cv::Point& q = poly[(i + 1) % n];
    if (y < std::min(p.y, q.y) || y > std::max(p.y, q.y)) continue;
    if (p.y == q.y) {
      lo = std::min({lo, static_cast<double>(p.x), static_cast<double>(q.x)});
      hi = std::max({hi, static_cast<double>(p.x), static_cast<double>(q.x)});
      continue;
    }
    const double x = p.x + (y - p.y) * (q.x - p.x) / static_cast<double>(q.y - p.y);
    lo = std::min(lo, x);
    hi = std::max(hi, x);
  }
  return lo <= hi;
}

}  // namespace

SurfaceMesh empty_mesh_grid(cv::Size image_size, int step_px) {
  if (step_px < 1) throw InputError(fmt::format("mesh: step_px must be ≥ 1, got {}", step_px));
  if (image_size.width <= 0 || image_size.height <= 0)
    throw InputError(fmt::format("mesh: empty image size {}×{}", image_size.width, image_size.height));
  SurfaceMesh m;
  m.step_px = step_px;
  m.origin_px = cv::Point(step_px / 2, step_px / 2);
  m.grid_cols = (image_size.width - 1 - m.origin_px.x) / step_px + 1;
  m.grid_rows = (image_size.height - 1 - m.origin_px.y) / step_px + 1;
  m.vertex_of_sample.assign(static_cast<std::size_t>(m.grid_cols) * static_cast<std::size_t>(m.grid_rows), -1);
  return m;
}

SurfaceMesh build_surface_mesh(const cv::Mat& disparity, const cv::Mat& mask, const RectifiedStereo& geometry,
                               const Eigen::Isometry3d& T_gripper_rect, const MeshOptions& options) {
  check_options(options);
  if (disparity.type() != CV_32FC1 || mask.type() != CV_8UC1 || disparity.size() != mask.size())
    throw InputError(fmt::format("mesh: expected a CV_32F disparity and a CV_8U mask of one size, got {}×{} {} and "
                                 "{}×{} {}",
                                 disparity.cols, disparity.rows, cv::typeToString(disparity.type()), mask.cols,
                                 mask.rows, cv::typeToString(mask.type())));
  SurfaceMesh m = empty_mesh_grid(disparity.size(), options.step_px);
  const cv::Rect box = cv::boundingRect(mask);
  if (box.area() == 0) return m;

  // Each row's first and last object pixel.
  std::vector<int> first(static_cast<std::size_t>(box.height), -1), last(static_cast<std::size_t>(box.height), -1);
  std::vector<cv::Point> extremes;
  extremes.reserve(static_cast<std::size_t>(2 * box.height));
  for (int y = box.y; y < box.y + box.height; ++y) {
    const uchar* row = mask.ptr<uchar>(y);
    int lo = box.x, hi = box.x + box.width - 1;
    while (lo <= hi && row[lo] == 0) ++lo;
    if (lo > hi) continue;
    while (row[hi] == 0) --hi;
    first[static_cast<std::size_t>(y - box.y)] = lo;
    last[static_cast<std::size_t>(y - box.y)] = hi;
    extremes.emplace_back(lo, y);
    extremes.emplace_back(hi, y);
  }
  std::vector<cv::Point> hull;
  if (options.convex_outline) cv::convexHull(extremes, hull);

  const int half = options.window_px / 2;
  std::array<float, kMaxWindowPx * kMaxWindowPx> values{};
  const int step = options.step_px;
  for (int r = 0; r < m.grid_rows; ++r) {
    const int y = m.origin_px.y + r * step;
    if (y < box.y || y >= box.y + box.height) continue;
    double lo = 0, hi = -1;
    if (options.convex_outline) {
      if (!polygon_span(hull, y, lo, hi)) continue;
    } else {
      if (first[static_cast<std::size_t>(y - box.y)] < 0) continue;
      lo = first[static_cast<std::size_t>(y - box.y)];
      hi = last[static_cast<std::size_t>(y - box.y)];
    }
    const uchar* mrow = mask.ptr<uchar>(y);
    for (int c = 0; c < m.grid_cols; ++c) {
      const int x = m.origin_px.x + c * step;
      if (x < lo - 1e-9 || x > hi + 1e-9) continue;
      int& slot = m.vertex_of_sample[static_cast<std::size_t>(m.sample_index(r, c))];
      slot = -2;  // inside the outline: a vertex or a hole
      if (mrow[x] == 0) {
        ++m.hole_samples;
        continue;
      }
      int known = 0, count = 0;
      for (int yy = std::max(0, y - half); yy <= std::min(disparity.rows - 1, y + half); ++yy) {
        const float* drow = disparity.ptr<float>(yy);
        for (int xx = std::max(0, x - half); xx <= std::min(disparity.cols - 1, x + half); ++xx) {
          ++count;
          if (std::isfinite(drow[xx])) values[static_cast<std::size_t>(known++)] = drow[xx];
        }
      }
      if (2 * known < count || known == 0) {
        ++m.hole_samples;
        continue;
      }
      auto mid = values.begin() + known / 2;
      std::nth_element(values.begin(), mid, values.begin() + known);
      const Eigen::Vector3d p = geometry.point_m(x, y, *mid);
      if (!p.allFinite()) {
        ++m.hole_samples;
        continue;
      }
      slot = static_cast<int>(m.vertices_m.size());
      m.vertices_m.push_back(T_gripper_rect * p);
      m.vertex_pixels.emplace_back(static_cast<float>(x), static_cast<float>(y));
    }
  }

  // Two triangles per grid square with four vertices, counter-clockwise as the
  // cameras see them (image v points down): (top-left, bottom-left, top-right) and
  // (top-right, bottom-left, bottom-right).
  for (int r = 0; r + 1 < m.grid_rows; ++r)
    for (int c = 0; c + 1 < m.grid_cols; ++c) {
      const int a = m.vertex_of_sample[static_cast<std::size_t>(m.sample_index(r, c))];
      const int b = m.vertex_of_sample[static_cast<std::size_t>(m.sample_index(r, c + 1))];
      const int l = m.vertex_of_sample[static_cast<std::size_t>(m.sample_index(r + 1, c))];
      const int d = m.vertex_of_sample[static_cast<std::size_t>(m.sample_index(r + 1, c + 1))];
      if (a < 0 || b < 0 || l < 0 || d < 0) continue;
      m.faces.emplace_back(a, l, b);
      m.faces.emplace_back(b, l, d);
    }
  return m;
}

}  // namespace softpick::monitor
