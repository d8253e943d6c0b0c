#include "vision/shadow_completion.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>

namespace softpick::detail {
namespace {

/// Where outside the outline the background is looked at [px]: just past the
/// mask's ±1 px edge, and beyond a shadow's soft edge. Both must be lit belt: a
/// dim rim of the fruit left out of the mask (the ends of its lit limb) would
/// otherwise pass for silhouette with the belt seen beyond it.
constexpr double kLookOutPx[] = {2.0, 4.0};
/// Fewer lit outline pixels than this, or a lit arc narrower than this seen from
/// the mask's centroid, do not fix even a circle. Without its shadowed side only
/// the lit part of a fruit's limb borders lit belt: under a low light ~130–150°.
constexpr std::size_t kMinLitPoints = 12;
constexpr double kMinLitArcDeg = 100.0;
/// An ellipse's five parameters need most of the outline; from a shorter arc a
/// fit drifts (and shrinks), and a circle, three parameters, is the better model
/// (a fruit seen from above is round to within its ~10 % squash).
constexpr double kMinEllipseArcDeg = 300.0;
/// A fruit seen from above: its outline's axes differ by squash and perspective,
/// never by this much.
constexpr double kMaxAxisRatio = 1.8;
/// The ellipse, grown by a margin for the outline pixels it runs through, must
/// hold nearly all of the fruit's pixels, and add at most the missing side (up to
/// 1.5× what was segmented, as when only a half is lit).
constexpr double kInsideMarginPx = 2.0;
constexpr double kMinPixelsInside = 0.9;
constexpr double kMaxGrowth = 2.5;
/// Pixels filling this share of the ellipse already: the fruit is whole, and a
/// fit from part of its outline would only add its own error.
constexpr double kWholeFill = 0.9;

/// Widest angle [deg] around `c` that the points span: 360° minus the largest gap.
double arc_spanned_deg(const std::vector<cv::Point2f>& points, cv::Point2d c) {
  std::vector<double> angles;
  angles.reserve(points.size());
  for (const auto& p : points) angles.push_back(std::atan2(p.y - c.y, p.x - c.x) * 180.0 / std::numbers::pi);
  std::sort(angles.begin(), angles.end());
  double largest_gap = 360.0 - (angles.back() - angles.front());
  for (std::size_t i = 1; i < angles.size(); ++i) largest_gap = std::max(largest_gap, angles[i] - angles[i - 1]);
  return 360.0 - largest_gap;
}

/// Least-squares circle through the points: the algebraic (Kåsa) fit, refined by
/// Gauss–Newton on the geometric distances (the algebraic fit alone shrinks on a
/// partial arc). nullopt when the points are degenerate (collinear).
std::optional<cv::RotatedRect> fit_circle(const std::vector<cv::Point2f>& points) {
  // x² + y² + D x + E y + F = 0, solved for D, E, F.
  cv::Matx33d A = cv::Matx33d::zeros();
  cv::Vec3d b(0, 0, 0);
  for (const auto& p : points) {
    const cv::Vec3d row(p.x, p.y, 1.0);
    A += row * row.t();
    b += row * -(double(p.x) * p.x + double(p.y) * p.y);
  }
  cv::Vec3d def;
  if (!cv::solve(A, b, def, cv::DECOMP_CHOLESKY)) return std::nullopt;
  double cx = -0.5 * def[0], cy = -0.5 * def[1];
  double r2 = cx * cx + cy * cy - def[2];
  if (!(r2 > 0)) return std::nullopt;
  double r = std::sqrt(r2);
  for (int iteration = 0; iteration < 10; ++iteration) {
    cv::Matx33d JtJ = cv::Matx33d::zeros();
    cv::Vec3d Jtr(0, 0, 0);
    for (const auto& p : points) {
      const double dx = cx - p.x, dy = cy - p.y, d = std::hypot(dx, dy);
      if (d < 1e-9) continue;
      const cv::Vec3d J(dx / d, dy / d, -1.0);  // ∂(d − r)/∂(cx, cy, r)
      JtJ += J * J.t();
      Jtr += J * (d - r);
    }
    cv::Vec3d step;
    if (!cv::solve(JtJ, Jtr, step, cv::DECOMP_CHOLESKY)) return std::nullopt;
    cx -= step[0], cy -= step[1], r -= step[2];
    if (std::abs(step[0]) + std::abs(step[1]) + std::abs(step[2]) < 1e-4) break;
  }
  if (!std::isfinite(cx) || !std::isfinite(cy) || !(r > 0)) return std::nullopt;
  return cv::RotatedRect(cv::Point2f(static_cast<float>(cx), static_cast<float>(cy)),
                         cv::Size2f(static_cast<float>(2 * r), static_cast<float>(2 * r)), 0.0f);
}

}  // namespace

void paint_ellipse(cv::Mat& mask8, cv::Point offset, const cv::RotatedRect& e) {
  const double a = 0.5 * e.size.width, b = 0.5 * e.size.height;
  if (!(a > 0 && b > 0)) return;
  const double th = e.angle * std::numbers::pi / 180.0, c = std::cos(th), s = std::sin(th);
  for (int y = 0; y < mask8.rows; ++y) {
    auto* row = mask8.ptr<uchar>(y);
    const double dy = y + offset.y - e.center.y;
    for (int x = 0; x < mask8.cols; ++x) {
      const double dx = x + offset.x - e.center.x;
      const double p = (dx * c + dy * s) / a, q = (-dx * s + dy * c) / b;
      if (p * p + q * q <= 1.0) row[x] = 255;
    }
  }
}

std::optional<cv::RotatedRect> complete_shadowed_outline(const cv::Mat& bgr, const cv::Mat& mask, cv::Point offset,
                                                         cv::Point2d centroid, const std::vector<cv::Point>& outline,
                                                         const ShadowCompletionParams& params) {
  if (outline.size() < kMinLitPoints) return std::nullopt;

  // Sort the outline into its part against lit background (the silhouette, where
  // it can be trusted) and its part against darkness (the shadowed side or the
  // cast shadow: the true silhouette may lie further out). Outline pixels whose
  // neighbour is outside the frame are neither: the border cuts the fruit there.
  std::vector<cv::Point2f> lit;
  std::size_t dark = 0;
  for (const cv::Point& p : outline) {
    const cv::Point2d d = cv::Point2d(p) - centroid;
    const double len = std::hypot(d.x, d.y);
    if (len < 1.0) continue;
    bool in_frame = true, is_dark = false, is_background = true;
    for (const double out_px : kLookOutPx) {
      const int qx = static_cast<int>(std::lround(p.x + d.x / len * out_px));
      const int qy = static_cast<int>(std::lround(p.y + d.y / len * out_px));
      if (qx < 0 || qy < 0 || qx >= bgr.cols || qy >= bgr.rows) {
        in_frame = false;
        break;
      }
      const cv::Vec3b q = bgr.at<cv::Vec3b>(qy, qx);
      if (q[0] + q[1] + q[2] < params.lit_limit) is_dark = true;
      else if (params.fruit_coloured && params.fruit_coloured(q)) is_background = false;
    }
    if (!in_frame) continue;
    if (is_dark) ++dark;
    else if (is_background) lit.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
  }
  const double judged = static_cast<double>(dark + lit.size());
  if (judged == 0 || static_cast<double>(dark) < params.min_dark_fraction * judged) return std::nullopt;
  if (lit.size() < kMinLitPoints) return std::nullopt;
  const double arc_deg = arc_spanned_deg(lit, centroid);
  if (arc_deg < kMinLitArcDeg) return std::nullopt;

  std::optional<cv::RotatedRect> fit;
  if (arc_deg >= kMinEllipseArcDeg) fit = cv::fitEllipseDirect(lit);
  else fit = fit_circle(lit);
  if (!fit) return std::nullopt;
  const cv::RotatedRect e = *fit;
  const double major = std::max(e.size.width, e.size.height), minor = std::min(e.size.width, e.size.height);
  if (!std::isfinite(e.center.x) || !std::isfinite(e.center.y) || !(minor >= 4.0) ||
      major > kMaxAxisRatio * minor)
    return std::nullopt;

  // The pixels inside the ellipse, and inside it grown by the margin.
  const double a = 0.5 * e.size.width, b = 0.5 * e.size.height;
  const double ga = a + kInsideMarginPx, gb = b + kInsideMarginPx;
  const double th = e.angle * std::numbers::pi / 180.0, c = std::cos(th), s = std::sin(th);
  double n_pixels = 0, n_inside = 0, n_filled = 0;
  for (int y = 0; y < mask.rows; ++y) {
    const uchar* row = mask.ptr<uchar>(y);
    const double dy = y + offset.y - e.center.y;
    for (int x = 0; x < mask.cols; ++x) {
      if (!row[x]) continue;
      const double dx = x + offset.x - e.center.x;
      const double p = dx * c + dy * s, q = -dx * s + dy * c;
      ++n_pixels;
      if ((p * p) / (ga * ga) + (q * q) / (gb * gb) <= 1.0) ++n_inside;
      if ((p * p) / (a * a) + (q * q) / (b * b) <= 1.0) ++n_filled;
    }
  }
  // The ellipse's pixels in the frame: its area, unless the frame cuts it.
  double n_ellipse = std::numbers::pi * a * b;
  const cv::Rect box = e.boundingRect();
  if ((box & cv::Rect(0, 0, bgr.cols, bgr.rows)) != box) {
    const cv::Rect in_frame = box & cv::Rect(0, 0, bgr.cols, bgr.rows);
    cv::Mat painted(in_frame.size(), CV_8U, cv::Scalar(0));
    paint_ellipse(painted, in_frame.tl(), e);
    n_ellipse = cv::countNonZero(painted);
  }
  if (n_inside < kMinPixelsInside * n_pixels || n_ellipse > kMaxGrowth * n_pixels) return std::nullopt;
  if (n_filled >= kWholeFill * n_ellipse) return std::nullopt;
  return e;
}

}  // namespace softpick::detail
