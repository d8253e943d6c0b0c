#include "support/hand_pattern_render.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace softpick::testing {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct Camera {
  Eigen::Vector3d origin_rect;
  double cx_px;
};

/// Albedo seen along a ray given in the pattern frame.
cv::Vec3d trace(const HandPatternSceneParams& p, const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  const double sq = p.square_m;
  const Eigen::Vector3d lo(-2 * sq - p.margin_m, -1.5 * sq - p.margin_m, -p.thickness_m);
  const Eigen::Vector3d hi(2 * sq + p.margin_m, 1.5 * sq + p.margin_m, 0);
  if (p.pattern_present) {
    // The board: slab entry into its box, and which face it enters by.
    double t0 = 0, t1 = kInf;
    int axis = -1;
    bool hit = true;
    for (int k = 0; k < 3 && hit; ++k) {
      if (std::abs(d[k]) < 1e-15) {
        hit = o[k] >= lo[k] && o[k] <= hi[k];
        continue;
      }
      double a = (lo[k] - o[k]) / d[k], b = (hi[k] - o[k]) / d[k];
      if (a > b) std::swap(a, b);
      if (a > t0) {
        t0 = a;
        axis = k;
      }
      t1 = std::min(t1, b);
      hit = t0 <= t1;
    }
    if (hit && axis >= 0) {
      if (axis != 2) return p.side_bgr;
      const Eigen::Vector3d q = o + t0 * d;
      const int col = static_cast<int>(std::floor((q.x() + 2 * sq) / sq));
      const int row = static_cast<int>(std::floor((1.5 * sq - q.y()) / sq));
      if (col < 0 || col > 3 || row < 0 || row > 2 || (col + row) % 2 != 0) return p.white_bgr;
      return p.colour_code_p0 && col == 0 && row == 0 ? p.coded_bgr : p.black_bgr;
    }
  }
  // The palm, under the board.
  if (std::abs(d.z()) > 1e-15) {
    const double t = (-p.thickness_m - o.z()) / d.z();
    const Eigen::Vector3d q = o + t * d;
    if (t > 0 && std::abs(q.x()) <= p.palm_half_size_m && std::abs(q.y()) <= p.palm_half_size_m) return p.palm_bgr;
  }
  return p.background_bgr;
}

Eigen::Vector2d project(const HandPatternSceneParams& p, const Camera& cam, const Eigen::Vector3d& p_rect) {
  const Eigen::Vector3d q = p_rect - cam.origin_rect;
  return {p.focal_px * q.x() / q.z() + cam.cx_px, p.focal_px * q.y() / q.z() + p.cy_px};
}

/// The board's projected box (its eight corners), padded, in the image.
cv::Rect board_rect(const HandPatternSceneParams& p, const Camera& cam, int pad_px) {
  const double sq = p.square_m;
  double u0 = kInf, v0 = kInf, u1 = -kInf, v1 = -kInf;
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d corner((i & 1 ? 1 : -1) * (2 * sq + p.margin_m), (i & 2 ? 1 : -1) * (1.5 * sq + p.margin_m),
                                 i & 4 ? -p.thickness_m : 0.0);
    const Eigen::Vector2d px = project(p, cam, p.T_rect_pattern * corner);
    u0 = std::min(u0, px.x());
    v0 = std::min(v0, px.y());
    u1 = std::max(u1, px.x());
    v1 = std::max(v1, px.y());
  }
  const cv::Rect r(cv::Point(static_cast<int>(std::floor(u0)) - pad_px, static_cast<int>(std::floor(v0)) - pad_px),
                   cv::Point(static_cast<int>(std::ceil(u1)) + pad_px + 1, static_cast<int>(std::ceil(v1)) + pad_px + 1));
  return r & cv::Rect(0, 0, p.width_px, p.height_px);
}

cv::Mat render_view(const HandPatternSceneParams& p, const Camera& cam, const cv::Rect& fine, cv::RNG& rng) {
  cv::Mat img(p.height_px, p.width_px, CV_8UC3);
  const Eigen::Isometry3d T_pattern_rect = p.T_rect_pattern.inverse();
  const Eigen::Vector3d o = T_pattern_rect * cam.origin_rect;
  const Eigen::Matrix3d R = T_pattern_rect.linear();
  const int n = std::max(1, p.supersampling);
  for (int v = 0; v < p.height_px; ++v)
    for (int u = 0; u < p.width_px; ++u) {
      const int s = fine.contains(cv::Point(u, v)) ? n : 1;
      cv::Vec3d sum(0, 0, 0);
      for (int i = 0; i < s; ++i)
        for (int j = 0; j < s; ++j) {
          const double x = u + (j + 0.5) / s - 0.5, y = v + (i + 0.5) / s - 0.5;
          const Eigen::Vector3d d = R * Eigen::Vector3d((x - cam.cx_px) / p.focal_px, (y - p.cy_px) / p.focal_px, 1);
          sum += trace(p, o, d);
        }
      sum *= 1.0 / (s * s);
      auto& px = img.at<cv::Vec3b>(v, u);
      for (int c = 0; c < 3; ++c) px[c] = cv::saturate_cast<std::uint8_t>(sum[c] + rng.gaussian(p.noise_sigma));
    }
  return img;
}

}  // namespace

std::array<Eigen::Vector3d, 6> hand_pattern_centres_m(double s) {
  return {Eigen::Vector3d(-1.5 * s, s, 0), Eigen::Vector3d(0.5 * s, s, 0),   Eigen::Vector3d(-0.5 * s, 0, 0),
          Eigen::Vector3d(1.5 * s, 0, 0),  Eigen::Vector3d(-1.5 * s, -s, 0), Eigen::Vector3d(0.5 * s, -s, 0)};
}

HandPatternImages render_hand_pattern(const HandPatternSceneParams& p) {
  const Camera left{Eigen::Vector3d::Zero(), p.cx_px};
  const Camera right{Eigen::Vector3d(p.baseline_m, 0, 0), p.cx_px + p.cx_offset_px};
  HandPatternImages out;
  // A user's selection: the board and a little of the palm around it.
  constexpr int kRoiPadPx = 6;
  out.left_roi = board_rect(p, left, kRoiPadPx);
  out.right_roi = board_rect(p, right, kRoiPadPx);
  cv::RNG rng(0x4a4d'0000ULL + p.seed);
  out.left = render_view(p, left, board_rect(p, left, kRoiPadPx + 2), rng);
  out.right = render_view(p, right, board_rect(p, right, kRoiPadPx + 2), rng);
  const auto centres = hand_pattern_centres_m(p.square_m);
  for (int i = 0; i < 6; ++i) {
    const Eigen::Vector3d c = p.T_rect_pattern * centres[i];
    const Eigen::Vector2d l = project(p, left, c), r = project(p, right, c);
    out.left_px[i] = cv::Point2d(l.x(), l.y());
    out.right_px[i] = cv::Point2d(r.x(), r.y());
  }
  return out;
}

}  // namespace softpick::testing
