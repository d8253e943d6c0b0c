#include "softpick/sim/renderer.hpp"

#include <fmt/format.h>

#include <opencv2/core/hal/intrin.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>
#include <type_traits>

#include "softpick/core/errors.hpp"

namespace softpick::sim {
namespace {

constexpr int kTextureCols = 4096;  // power of two: wrapping along the belt is a mask
constexpr double kRailWidthM = 0.04;
const Eigen::Vector3d kLightDir = Eigen::Vector3d(-0.35, 0.30, 1.0).normalized();  // towards the light

/// Bytes of the sensor-noise table (per sign): 128 KiB, against 0.9 MB per frame.
constexpr std::size_t kNoiseTableBytes = std::size_t{1} << 17;

inline std::uint8_t sat(double v) { return static_cast<std::uint8_t>(std::clamp(v + 0.5, 0.0, 255.0)); }

/// Texture of the belt in belt coordinates (rows across, columns along), with the
/// leaves and stains lying on it. Periodic along the belt so it can scroll forever.
cv::Mat make_belt_texture(const Scene& scene, std::uint32_t seed, double texel_m) {
  const int rows = static_cast<int>(std::ceil(scene.belt.width_m / texel_m));
  const double loop_m = kTextureCols * texel_m;
  std::mt19937 rng(seed ^ 0x5eed7e11u);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<float> grain(0.0f, 0.03f);
  // Low-frequency mottling: a few separable sinusoids with an integer number of
  // cycles per loop, so the texture has no seam.
  cv::Mat shade(rows, kTextureCols, CV_32F, cv::Scalar(1.0f));
  for (int term = 0; term < 6; ++term) {
    const int n_along = 1 + static_cast<int>(unit(rng) * 24);
    const double k_across = (0.5 + unit(rng) * 6.0) / scene.belt.width_m;
    const double ph1 = 2 * M_PI * unit(rng), ph2 = 2 * M_PI * unit(rng);
    const float amp = static_cast<float>(0.025 * unit(rng) + 0.01);
    std::vector<float> col(kTextureCols), row(rows);
    for (int c = 0; c < kTextureCols; ++c) col[c] = static_cast<float>(std::sin(2 * M_PI * n_along * c / kTextureCols + ph1));
    for (int r = 0; r < rows; ++r) row[r] = static_cast<float>(std::cos(2 * M_PI * k_across * r * texel_m + ph2));
    for (int r = 0; r < rows; ++r) {
      float* p = shade.ptr<float>(r);
      for (int c = 0; c < kTextureCols; ++c) p[c] += amp * row[r] * col[c];
    }
  }
  // Transverse ribs every loop/64 (≈ 32 mm), slightly darker.
  const double rib_period = kTextureCols / 64.0;
  std::vector<float> rib(kTextureCols);
  for (int c = 0; c < kTextureCols; ++c) {
    const double x = std::fmod(c, rib_period) / rib_period - 0.5;
    rib[c] = static_cast<float>(1.0 - 0.10 * std::exp(-x * x / (2 * 0.04 * 0.04)));
  }
  cv::Mat tex(rows, kTextureCols, CV_8UC3);
  const auto& base = scene.belt.colour_bgr;
  for (int r = 0; r < rows; ++r) {
    const float* s = shade.ptr<float>(r);
    auto* p = tex.ptr<cv::Vec3b>(r);
    for (int c = 0; c < kTextureCols; ++c) {
      const double k = s[c] * rib[c] * (1.0f + grain(rng));
      p[c] = cv::Vec3b(sat(base[0] * k), sat(base[1] * k), sat(base[2] * k));
    }
  }
  // Distractors, kept 100 mm clear of the seam so none is cut by the wrap.
  const double seam_m = 0.1;
  auto to_px = [&](double s_m, double w_m) {
    return cv::Point2d(s_m / texel_m, (w_m + 0.5 * scene.belt.width_m) / texel_m);
  };
  for (int i = 0; i < scene.distractors.stains; ++i) {
    const double s = seam_m + unit(rng) * (loop_m - 2 * seam_m);
    const double w = (unit(rng) - 0.5) * scene.belt.width_m * 0.9;
    const double radius = 0.008 + 0.02 * unit(rng);
    const double darken = 0.55 + 0.3 * unit(rng);
    const cv::Vec3d tint(0.8, 0.9, 1.1);  // brownish
    const cv::Point2d c = to_px(s, w);
    const int rpx = static_cast<int>(radius / texel_m * 2.2) + 2;
    cv::Rect roi(static_cast<int>(c.x) - rpx, static_cast<int>(c.y) - rpx, 2 * rpx, 2 * rpx);
    roi &= cv::Rect(0, 0, tex.cols, tex.rows);
    if (roi.empty()) continue;
    cv::Mat mask(roi.size(), CV_8U, cv::Scalar(0));
    const int blobs = 3 + static_cast<int>(unit(rng) * 4);
    for (int b = 0; b < blobs; ++b) {
      const cv::Point2d o = c + cv::Point2d((unit(rng) - 0.5) * rpx, (unit(rng) - 0.5) * rpx) - cv::Point2d(roi.x, roi.y);
      cv::circle(mask, cv::Point(static_cast<int>(o.x), static_cast<int>(o.y)),
                 static_cast<int>(radius / texel_m * (0.4 + 0.6 * unit(rng))), cv::Scalar(255), cv::FILLED, cv::LINE_AA);
    }
    cv::GaussianBlur(mask, mask, cv::Size(0, 0), 3.0);
    cv::Mat sub = tex(roi);
    for (int r = 0; r < roi.height; ++r)
      for (int q = 0; q < roi.width; ++q) {
        const double a = mask.at<std::uint8_t>(r, q) / 255.0;
        if (a <= 0) continue;
        auto& px = sub.at<cv::Vec3b>(r, q);
        for (int ch = 0; ch < 3; ++ch) px[ch] = sat(px[ch] * (1.0 - a + a * darken * tint[ch]));
      }
  }
  for (int i = 0; i < scene.distractors.leaves; ++i) {
    const double s = seam_m + unit(rng) * (loop_m - 2 * seam_m);
    const double w = (unit(rng) - 0.5) * scene.belt.width_m * 0.9;
    const double len = 0.025 + 0.035 * unit(rng), wid = len * (0.3 + 0.15 * unit(rng));
    const double angle = 360.0 * unit(rng);
    // Dark green to olive-brown: a leaf, not a lime.
    const double g = 70 + 40 * unit(rng), r = 30 + 60 * unit(rng);
    const cv::Scalar colour(25 + 10 * unit(rng), g, r);
    const cv::Point2d c = to_px(s, w);
    cv::ellipse(tex, cv::RotatedRect(cv::Point2f(static_cast<float>(c.x), static_cast<float>(c.y)),
                                     cv::Size2f(static_cast<float>(len / texel_m), static_cast<float>(wid / texel_m)),
                                     static_cast<float>(angle)),
                colour, cv::FILLED, cv::LINE_AA);
    // The midrib.
    const double ca = std::cos(angle * M_PI / 180), sa = std::sin(angle * M_PI / 180);
    const cv::Point2d half(0.5 * len / texel_m * ca, 0.5 * len / texel_m * sa);
    cv::line(tex, c - half * 0.9, c + half * 0.9, colour * 1.3, 2, cv::LINE_AA);
  }
  return tex;
}

/// Arithmetic written once for one float or four SIMD lanes (V = float or
/// cv::v_float32x4): a row's vector loop and its scalar tail then compute the
/// same operations in the same order, so a pixel's value does not depend on
/// where its row's vector steps start.
template <typename V>
struct Lanes {
  static V splat(float value) {
    if constexpr (std::is_same_v<V, float>) return value; else return cv::v_setall_f32(value);
  }
  static V max(V a, V b) { if constexpr (std::is_same_v<V, float>) return std::max(a, b); else return cv::v_max(a, b); }
  static V min(V a, V b) { if constexpr (std::is_same_v<V, float>) return std::min(a, b); else return cv::v_min(a, b); }
  static V sqrt(V a) { if constexpr (std::is_same_v<V, float>) return std::sqrt(a); else return cv::v_sqrt(a); }
  /// l > r ? a : b, lane by lane.
  static V select_gt(V l, V r, V a, V b) {
    if constexpr (std::is_same_v<V, float>) return l > r ? a : b; else return cv::v_select(l > r, a, b);
  }
};

struct PlaneMap {
  // For a camera ray m = (x, y, 1): λ = num / (rz·m); plane coords = o + λ (ra·m, rb·m).
  double rz0, rz1, rz2, ra0, ra1, ra2, rb0, rb1, rb2, num, oa, ob;
};

/// Maps camera rays to coordinates (a, b) on the plane z = h of frame F, given T_F_camera.
PlaneMap plane_map(const Eigen::Isometry3d& T_F_camera, double h, const Eigen::Vector2d& axis_a,
                   const Eigen::Vector2d& axis_b, const Eigen::Vector2d& origin) {
  const Eigen::Matrix3d& R = T_F_camera.linear();
  const Eigen::Vector3d& t = T_F_camera.translation();
  const Eigen::RowVector3d ra = axis_a.x() * R.row(0) + axis_a.y() * R.row(1);
  const Eigen::RowVector3d rb = axis_b.x() * R.row(0) + axis_b.y() * R.row(1);
  PlaneMap m{};
  m.rz0 = R(2, 0), m.rz1 = R(2, 1), m.rz2 = R(2, 2);
  m.ra0 = ra(0), m.ra1 = ra(1), m.ra2 = ra(2);
  m.rb0 = rb(0), m.rb1 = rb(1), m.rb2 = rb(2);
  m.num = h - t.z();
  m.oa = axis_a.dot(t.head<2>() - origin);
  m.ob = axis_b.dot(t.head<2>() - origin);
  return m;
}

/// Plane coordinates of a ray; false when the ray does not reach the plane.
inline bool map_ray(const PlaneMap& m, double x, double y, double& a, double& b) {
  const double dz = m.rz0 * x + m.rz1 * y + m.rz2;
  const double lambda = m.num / dz;
  if (!(lambda > 0) || !std::isfinite(lambda)) return false;
  a = m.oa + lambda * (m.ra0 * x + m.ra1 * y + m.ra2);
  b = m.ob + lambda * (m.rb0 * x + m.rb1 * y + m.rb2);
  return true;
}

}  // namespace

Renderer::Renderer(const Scene& scene, std::uint32_t seed)
    : scene_(scene),
      seed_(seed),
      camera_(scene.camera.intrinsics),
      T_flange_camera_(scene.camera.T_flange_camera),
      width_(scene.camera.intrinsics.image_width_px),
      height_(scene.camera.intrinsics.image_height_px) {
  if (width_ <= 0 || height_ <= 0)
    throw InputError(fmt::format("Renderer: image size must be positive, got {}×{} px", width_, height_));
  rays_.resize(static_cast<std::size_t>(width_) * height_ * 2);
  for (int v = 0; v < height_; ++v)
    for (int u = 0; u < width_; ++u) {
      const Eigen::Vector2d n = camera_.undistort_to_normalized({u, v});
      const std::size_t i = (static_cast<std::size_t>(v) * width_ + u) * 2;
      rays_[i] = static_cast<float>(n.x());
      rays_[i + 1] = static_cast<float>(n.y());
      max_normalized_radius_ = std::max(max_normalized_radius_, n.norm());
    }
  belt_texture_ = make_belt_texture(scene_, seed_, texel_m_);
  if (scene_.camera.noise_sigma > 0) {
    std::mt19937 rng(seed_ ^ 0x0415e5u);
    std::normal_distribution<double> noise(0.0, scene_.camera.noise_sigma);
    // Stored as its positive and negative parts, so a frame adds one and
    // subtracts the other with saturating (SIMD) byte arithmetic: the same as
    // clamping pixel + noise, since one of the two is always zero. The table is
    // small enough to stay in cache (a frame is 0.9 MB of noise otherwise); each
    // image row reads it from its own random offset.
    const std::size_t n = kNoiseTableBytes + static_cast<std::size_t>(width_) * 3;
    noise_pos_.resize(n);
    noise_neg_.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const long x = std::clamp(std::lround(noise(rng)), -127L, 127L);
      noise_pos_[i] = static_cast<std::uint8_t>(std::max(0L, x));
      noise_neg_[i] = static_cast<std::uint8_t>(std::max(0L, -x));
    }
  }
}

std::optional<Eigen::Vector2d> Renderer::project(const Eigen::Isometry3d& T_base_flange,
                                                 const Eigen::Vector3d& p_base_m) const {
  const Eigen::Vector3d p = (T_base_flange * T_flange_camera_).inverse() * p_base_m;
  if (p.z() <= 1e-9) return std::nullopt;
  return camera_.project(p);
}

Eigen::Vector2d Renderer::blur_vector_px(const Eigen::Isometry3d& T_base_flange) const {
  const auto& b = scene_.belt;
  const double len = b.speed_m_s * scene_.camera.exposure_s;
  if (len <= 0) return Eigen::Vector2d::Zero();
  const Eigen::Isometry3d T_base_camera = T_base_flange * T_flange_camera_;
  const Eigen::Vector3d d = T_base_camera.linear().col(2);
  if (std::fabs(d.z()) < 1e-6) return Eigen::Vector2d::Zero();
  const double lambda = (b.height_m - T_base_camera.translation().z()) / d.z();
  if (lambda <= 0) return Eigen::Vector2d::Zero();
  const Eigen::Vector3d p0 = T_base_camera.translation() + lambda * d;
  const Eigen::Vector3d p1 = p0 + len * Eigen::Vector3d(b.direction.x(), b.direction.y(), 0.0);
  const auto u0 = project(T_base_flange, p0), u1 = project(T_base_flange, p1);
  if (!u0 || !u1) return Eigen::Vector2d::Zero();
  return *u1 - *u0;
}

void Renderer::render_belt(cv::Mat& img, const Eigen::Isometry3d& T_base_camera, double travel_m) {
  const auto& belt = scene_.belt;
  const PlaneMap m = plane_map(T_base_camera, belt.height_m, belt.direction, belt.across(), belt.centre_xy_m);
  const double loop_m = kTextureCols * texel_m_;
  const double travel_mod = std::fmod(travel_m, loop_m);
  const double inv_texel = 1.0 / texel_m_;
  // Material coordinate (s − travel) in texels, shifted positive so truncation is floor.
  const double s_shift = (4.0 * loop_m - travel_mod) * inv_texel;
  const double half_w = 0.5 * belt.width_m;
  const int tex_rows = belt_texture_.rows;
  const cv::Vec3b floor_bgr(62, 64, 66), sky_bgr(30, 30, 30);
  // Single precision in the per-pixel loop: 1 texel is 0.5 mm, float resolves µm.
  const float rz0 = static_cast<float>(m.rz0), rz1 = static_cast<float>(m.rz1), rz2 = static_cast<float>(m.rz2);
  const float ra0 = static_cast<float>(m.ra0), ra1 = static_cast<float>(m.ra1), ra2 = static_cast<float>(m.ra2);
  const float rb0 = static_cast<float>(m.rb0), rb1 = static_cast<float>(m.rb1), rb2 = static_cast<float>(m.rb2);
  const float num = static_cast<float>(m.num);
  // Texel coordinates directly: col = s/texel + shift, row = (w + half_w)/texel.
  const float fs = static_cast<float>(inv_texel), s0 = static_cast<float>(m.oa * inv_texel + s_shift);
  const float w0 = static_cast<float>((m.ob + half_w) * inv_texel);
  const float s_lo = static_cast<float>(belt.start_m * inv_texel + s_shift);
  const float s_hi = static_cast<float>(belt.end_m * inv_texel + s_shift);
  const float rail_lo = static_cast<float>(-kRailWidthM * inv_texel);
  const float rail_hi = static_cast<float>((belt.width_m + kRailWidthM) * inv_texel);
  const float rows_f = static_cast<float>(tex_rows);
  const float rail_texels = static_cast<float>(kRailWidthM * inv_texel);
  const cv::Vec3b* tex = belt_texture_.ptr<cv::Vec3b>(0);
  const std::size_t tex_step = belt_texture_.step1() / 3;
  // Two passes per row: the projective map (a division per pixel) in a branch-free
  // loop the compiler vectorises, then the texel lookups.
  std::vector<float>& row_s = belt_row_s_;
  std::vector<float>& row_w = belt_row_w_;
  std::vector<float>& row_l = belt_row_l_;
  row_s.resize(static_cast<std::size_t>(width_));
  row_w.resize(static_cast<std::size_t>(width_));
  row_l.resize(static_cast<std::size_t>(width_));
  float* __restrict ps = row_s.data();
  float* __restrict pw = row_w.data();
  float* __restrict pl = row_l.data();
  for (int v = 0; v < height_; ++v) {
    auto* out = img.ptr<cv::Vec3b>(v);
    const float* __restrict ray = &rays_[static_cast<std::size_t>(v) * width_ * 2];
    int u = 0;
#if CV_SIMD128
    {
      const cv::v_float32x4 vrz0 = cv::v_setall_f32(rz0), vrz1 = cv::v_setall_f32(rz1), vrz2 = cv::v_setall_f32(rz2);
      const cv::v_float32x4 vra0 = cv::v_setall_f32(ra0), vra1 = cv::v_setall_f32(ra1), vra2 = cv::v_setall_f32(ra2);
      const cv::v_float32x4 vrb0 = cv::v_setall_f32(rb0), vrb1 = cv::v_setall_f32(rb1), vrb2 = cv::v_setall_f32(rb2);
      const cv::v_float32x4 vnum = cv::v_setall_f32(num), vfs = cv::v_setall_f32(fs);
      const cv::v_float32x4 vs0 = cv::v_setall_f32(s0), vw0 = cv::v_setall_f32(w0);
      // The same operations in the same order as the scalar tail: identical results.
      for (; u + 4 <= width_; u += 4) {
        cv::v_float32x4 x, y;
        cv::v_load_deinterleave(ray + 2 * u, x, y);
        const cv::v_float32x4 lambda = vnum / (vrz0 * x + vrz1 * y + vrz2);
        cv::v_store(pl + u, lambda);
        cv::v_store(ps + u, vs0 + lambda * vfs * (vra0 * x + vra1 * y + vra2));
        cv::v_store(pw + u, vw0 + lambda * vfs * (vrb0 * x + vrb1 * y + vrb2));
      }
    }
#endif
    for (; u < width_; ++u) {
      const float x = ray[2 * u], y = ray[2 * u + 1];
      const float lambda = num / (rz0 * x + rz1 * y + rz2);
      pl[u] = lambda;
      ps[u] = s0 + lambda * fs * (ra0 * x + ra1 * y + ra2);
      pw[u] = w0 + lambda * fs * (rb0 * x + rb1 * y + rb2);
    }
    for (u = 0; u < width_; ++u) {
      const float lambda = pl[u];
      if (!(lambda > 0.0f) || lambda > 1e4f) {  // the ray never reaches the belt plane
        out[u] = sky_bgr;
        continue;
      }
      const float sc = ps[u], wr = pw[u];
      if (sc < s_lo || sc > s_hi || wr < rail_lo || wr >= rail_hi) {
        out[u] = floor_bgr;
      } else if (wr >= 0.0f && wr < rows_f) {
        const int col = static_cast<int>(sc) & (kTextureCols - 1);
        out[u] = tex[static_cast<std::size_t>(wr) * tex_step + static_cast<std::size_t>(col)];
      } else {
        // Brushed steel side rail, brighter towards the belt edge.
        const float d = wr < 0.0f ? -wr : wr - rows_f;
        const float k = 1.0f - 0.4f * d / rail_texels;
        out[u] = cv::Vec3b(sat(165 * k), sat(165 * k), sat(160 * k));
      }
    }
  }
}

bool Renderer::pixel_box(const Eigen::Isometry3d& T_camera_base, const std::vector<Eigen::Vector3d>& corners_base,
                         cv::Rect& box) const {
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  int in_front = 0;
  for (const auto& c : corners_base) {
    const Eigen::Vector3d p = T_camera_base * c;
    if (p.z() <= 1e-4) continue;
    ++in_front;
    x0 = std::min(x0, p.x() / p.z()), x1 = std::max(x1, p.x() / p.z());
    y0 = std::min(y0, p.y() / p.z()), y1 = std::max(y1, p.y() / p.z());
  }
  if (in_front == 0) return false;
  if (in_front < static_cast<int>(corners_base.size())) {  // straddles the camera plane: rare, be safe
    box = cv::Rect(0, 0, width_, height_);
    return true;
  }
  const double r = max_normalized_radius_ * 1.02;
  if (x1 < -r || x0 > r || y1 < -r || y0 > r) return false;
  x0 = std::max(x0, -r), x1 = std::min(x1, r), y0 = std::max(y0, -r), y1 = std::min(y1, r);
  // The image of the normalized rectangle is bounded by the image of its border
  // (the distortion is monotonic inside the field of view).
  const auto& k = camera_.intrinsics();
  double u0 = 1e300, u1 = -1e300, v0 = 1e300, v1 = -1e300;
  constexpr int kSamples = 12;
  for (int e = 0; e < 4; ++e)
    for (int i = 0; i <= kSamples; ++i) {
      const double f = static_cast<double>(i) / kSamples;
      Eigen::Vector2d n = e == 0 ? Eigen::Vector2d(x0 + f * (x1 - x0), y0)
                        : e == 1 ? Eigen::Vector2d(x0 + f * (x1 - x0), y1)
                        : e == 2 ? Eigen::Vector2d(x0, y0 + f * (y1 - y0))
                                 : Eigen::Vector2d(x1, y0 + f * (y1 - y0));
      if (n.norm() > r) n *= r / n.norm();
      const Eigen::Vector2d d = camera_.distort_normalized(n);
      const double u = k.fx_px * d.x() + k.skew * d.y() + k.cx_px, v = k.fy_px * d.y() + k.cy_px;
      u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
    }
  const int iu0 = std::max(0, static_cast<int>(std::floor(u0)) - 2);
  const int iv0 = std::max(0, static_cast<int>(std::floor(v0)) - 2);
  const int iu1 = std::min(width_ - 1, static_cast<int>(std::ceil(u1)) + 2);
  const int iv1 = std::min(height_ - 1, static_cast<int>(std::ceil(v1)) + 2);
  if (iu1 < iu0 || iv1 < iv0) return false;
  box = cv::Rect(iu0, iv0, iu1 - iu0 + 1, iv1 - iv0 + 1);
  return true;
}

void Renderer::render_checkerboard(cv::Mat& img, const Eigen::Isometry3d& T_base_camera) {
  const auto& cb = scene_.checkerboard;
  const double sq = cb.square_mm * 1e-3, margin = cb.margin_mm * 1e-3;
  const double a_min = -sq - margin, a_max = cb.cols * sq + margin;
  const double b_min = -sq - margin, b_max = cb.rows * sq + margin;
  std::vector<Eigen::Vector3d> corners;
  for (double a : {a_min, a_max})
    for (double b : {b_min, b_max}) corners.push_back(cb.T_base_board * Eigen::Vector3d(a, b, 0));
  cv::Rect box;
  if (!pixel_box(T_base_camera.inverse(), corners, box)) return;
  const Eigen::Isometry3d T_board_camera = cb.T_base_board.inverse() * T_base_camera;
  const PlaneMap m = plane_map(T_board_camera, 0.0, Eigen::Vector2d::UnitX(), Eigen::Vector2d::UnitY(),
                               Eigen::Vector2d::Zero());
  // Board coordinates of every pixel centre of the box (NaN where the ray misses).
  const int bw = box.width, bh = box.height;
  scratch_.assign(static_cast<std::size_t>(bw) * bh * 2, std::numeric_limits<float>::quiet_NaN());
  for (int y = 0; y < bh; ++y)
    for (int x = 0; x < bw; ++x) {
      const std::size_t r = (static_cast<std::size_t>(y + box.y) * width_ + (x + box.x)) * 2;
      double a, b;
      if (map_ray(m, rays_[r], rays_[r + 1], a, b)) {
        scratch_[(static_cast<std::size_t>(y) * bw + x) * 2] = static_cast<float>(a);
        scratch_[(static_cast<std::size_t>(y) * bw + x) * 2 + 1] = static_cast<float>(b);
      }
    }
  constexpr double kWhite = 225, kBlack = 22;
  auto value_at = [&](double a, double b, double& cover) -> double {
    if (a < a_min || a > a_max || b < b_min || b > b_max) return cover = 0, 0.0;
    cover = 1;
    if (a < -sq || a >= cb.cols * sq || b < -sq || b >= cb.rows * sq) return kWhite;
    const long i = static_cast<long>(std::floor(a / sq)), j = static_cast<long>(std::floor(b / sq));
    return ((i + j) & 1) == 0 ? kBlack : kWhite;
  };
  auto at = [&](int x, int y, int c) { return scratch_[(static_cast<std::size_t>(y) * bw + x) * 2 + c]; };
  for (int y = 0; y < bh; ++y) {
    auto* out = img.ptr<cv::Vec3b>(y + box.y) + box.x;
    for (int x = 0; x < bw; ++x) {
      const double a = at(x, y, 0), b = at(x, y, 1);
      if (std::isnan(a)) continue;
      // Jacobian of (a, b) per pixel, by differences with the neighbours.
      const int xl = std::max(0, x - 1), xr = std::min(bw - 1, x + 1);
      const int yu = std::max(0, y - 1), yd = std::min(bh - 1, y + 1);
      if (xr == xl || yd == yu) continue;
      const double dadu = (at(xr, y, 0) - at(xl, y, 0)) / (xr - xl), dbdu = (at(xr, y, 1) - at(xl, y, 1)) / (xr - xl);
      const double dadv = (at(x, yd, 0) - at(x, yu, 0)) / (yd - yu), dbdv = (at(x, yd, 1) - at(x, yu, 1)) / (yd - yu);
      if (!std::isfinite(dadu + dbdu + dadv + dbdv)) continue;
      const double ga = std::sqrt(dadu * dadu + dadv * dadv) + 1e-12, gb = std::sqrt(dbdu * dbdu + dbdv * dbdv) + 1e-12;
      // Distance (in pixels) to the nearest square edge or board border, per axis.
      auto edge_px = [&](double c, double g, double lo, double hi) {
        const double grid = std::fabs(c - sq * std::round(c / sq));
        return std::min({grid, std::fabs(c - lo), std::fabs(c - hi)}) / g;
      };
      double cover = 0, value = 0;
      if (edge_px(a, ga, a_min, a_max) > 1.0 && edge_px(b, gb, b_min, b_max) > 1.0) {
        value = value_at(a, b, cover);
      } else {
        // 16 samples of the pixel's footprint (affine within one pixel) on an n-rooks
        // pattern: every row and column of a 16×16 grid holds one sample, so an edge
        // aligned with the pixel grid is still placed to 1/16 px.
        static constexpr int kRooks[16] = {9, 3, 13, 6, 0, 11, 4, 15, 8, 2, 12, 5, 14, 7, 1, 10};
        double sum = 0, covered = 0;
        for (int i = 0; i < 16; ++i) {
          const double du = (i + 0.5) / 16.0 - 0.5, dv = (kRooks[i] + 0.5) / 16.0 - 0.5;
          double c = 0;
          const double val = value_at(a + dadu * du + dadv * dv, b + dbdu * du + dbdv * dv, c);
          sum += val * c;
          covered += c;
        }
        cover = covered / 16.0;
        value = covered > 0 ? sum / covered : 0.0;
      }
      if (cover <= 0) continue;
      for (int ch = 0; ch < 3; ++ch) out[x][ch] = sat(cover * value + (1 - cover) * out[x][ch]);
    }
  }
}

std::optional<Eigen::Vector2d> Renderer::project_from_camera(const Eigen::Vector3d& p_camera_m) const {
  if (p_camera_m.z() <= 1e-4 || p_camera_m.head<2>().norm() / p_camera_m.z() > 1.02 * max_normalized_radius_)
    return std::nullopt;
  return camera_.project(p_camera_m);
}

void Renderer::render_fruit(cv::Mat& img, const Eigen::Isometry3d& T_base_camera, const Fruit& f,
                            const Eigen::Vector3d& centre, RenderTruth* truth, const FruitLighting& light) {
  const Eigen::Vector3d& to_light = light.to_light;
  const Eigen::Matrix3d Rf = f.rotation();
  const Eigen::Vector3d& ax = f.semi_axes_m;
  const Eigen::Isometry3d T_camera_base = T_base_camera.inverse();
  // Contact shadow: a soft dark patch on the belt around the contact point, pushed
  // away from the light.
  {
    const double spread = 1.35;
    const Eigen::Vector2d offset = -to_light.head<2>() / to_light.z() * ax.z() * light.contact_shadow_shift;
    const Eigen::Vector3d c0(centre.x() + offset.x(), centre.y() + offset.y(), scene_.belt.height_m);
    // The patch is smooth and cosmetic, so it is drawn as the ellipse its projected
    // centre and semi-axes span in the image (no per-pixel ray): ρ² = |E⁻¹(p − c)|².
    const auto pc = project_from_camera(T_camera_base * c0);
    const auto pa = project_from_camera(T_camera_base * (c0 + Rf * Eigen::Vector3d(spread * ax.x(), 0, 0)));
    const auto pb = project_from_camera(T_camera_base * (c0 + Rf * Eigen::Vector3d(0, spread * ax.y(), 0)));
    if (pc && pa && pb) {
      Eigen::Matrix2d E;
      E.col(0) = *pa - *pc, E.col(1) = *pb - *pc;
      if (std::fabs(E.determinant()) > 1e-6) {
        const Eigen::Matrix2d Q = E.inverse().transpose() * E.inverse();  // ρ² = dᵀ Q d
        // Row v: ρ² = Q00 du² + 2 Q01 du dv + Q11 dv² < 1, an interval of du.
        const double extent_v = std::sqrt(Q(0, 0) / Q.determinant());
        const int v0 = std::max(0, static_cast<int>(std::ceil(pc->y() - extent_v)));
        const int v1 = std::min(height_ - 1, static_cast<int>(std::floor(pc->y() + extent_v)));
        for (int v = v0; v <= v1; ++v) {
          const double dv = v - pc->y();
          const double disc = Q(0, 1) * Q(0, 1) * dv * dv - Q(0, 0) * (Q(1, 1) * dv * dv - 1.0);
          if (disc <= 0) continue;
          const double mid = pc->x() - Q(0, 1) * dv / Q(0, 0), half = std::sqrt(disc) / Q(0, 0);
          const int u0 = std::max(0, static_cast<int>(std::ceil(mid - half)));
          const int u1 = std::min(width_ - 1, static_cast<int>(std::floor(mid + half)));
          auto* out = img.ptr<cv::Vec3b>(v);
          // ρ² along the row is a quadratic in du: ρ² = a du² + b du + c.
          const float a = static_cast<float>(Q(0, 0)), b = static_cast<float>(2 * Q(0, 1) * dv),
                      c = static_cast<float>(Q(1, 1) * dv * dv);
          const float du0 = static_cast<float>(u0 - pc->x());
          const int n = u1 - u0 + 1;
          shadow_row_.resize(static_cast<std::size_t>(width_) + 4);
          std::int32_t* __restrict kk = shadow_row_.data();
          int i = 0;
#if CV_SIMD128
          {
            const cv::v_float32x4 va = cv::v_setall_f32(a), vb = cv::v_setall_f32(b), vc = cv::v_setall_f32(c);
            const cv::v_float32x4 zero = cv::v_setall_f32(0.0f), one = cv::v_setall_f32(1.0f);
            const cv::v_float32x4 k256 = cv::v_setall_f32(256.0f), kdark = cv::v_setall_f32(0.45f * 256.0f);
            const cv::v_float32x4 ramp(0.0f, 1.0f, 2.0f, 3.0f);
            for (; i + 4 <= n; i += 4) {
              const cv::v_float32x4 du = cv::v_setall_f32(du0 + static_cast<float>(i)) + ramp;
              const cv::v_float32x4 w = cv::v_max(zero, one - ((va * du + vb) * du + vc));
              cv::v_store(kk + i, cv::v_trunc(k256 - kdark * w * w));
            }
          }
#endif
          for (; i < n; ++i) {
            const float du = du0 + static_cast<float>(i);
            const float w = std::max(0.0f, 1.0f - ((a * du + b) * du + c));
            kk[i] = static_cast<std::int32_t>(256.0f - 0.45f * 256.0f * w * w);
          }
          for (i = 0; i < n; ++i) {
            const int k = kk[i];
            if (k >= 256) continue;
            auto& px = out[u0 + i];
            for (int ch = 0; ch < 3; ++ch) px[ch] = static_cast<std::uint8_t>((px[ch] * k) >> 8);
          }
        }
      }
    }
  }
  std::vector<Eigen::Vector3d> corners;
  for (double sx : {-1.0, 1.0})
    for (double sy : {-1.0, 1.0})
      for (double sz : {-1.0, 1.0}) corners.push_back(centre + Rf * Eigen::Vector3d(sx * ax.x(), sy * ax.y(), sz * ax.z()));
  cv::Rect box;
  if (!pixel_box(T_camera_base, corners, box)) return;
  // Ray in the camera frame m = (x, y, 1) → unit-sphere frame of the ellipsoid:
  // e = M m, origin q = S⁻¹ Rfᵀ (camera centre − fruit centre).
  const Eigen::Matrix3d Sinv = ax.cwiseInverse().asDiagonal();
  const Eigen::Matrix3d M = Sinv * Rf.transpose() * T_base_camera.linear();
  const Eigen::Vector3d q = Sinv * Rf.transpose() * (T_base_camera.translation() - centre);
  const double C = q.squaredNorm() - 1.0;
  if (C <= 0) return;  // the camera is inside the fruit
  const double depth = (T_camera_base * centre).z();
  if (depth <= 0) return;
  const auto& k = camera_.intrinsics();
  const double radius_px = 0.5 * (k.fx_px + k.fy_px) * ax.mean() / depth;
  // Unit-sphere point → base-frame normal (unnormalised). Lighting uses the
  // direction from the fruit centre to the camera for the view: the fruit is small
  // against its distance, and this keeps the per-pixel work to a few dot products.
  const Eigen::Matrix3d N = Rf * Sinv;
  const Eigen::Vector3d view = (T_base_camera.translation() - centre).normalized();
  const Eigen::Vector3d half = (to_light + view).normalized();
  // Rows of M, N and the light/half vectors as single-precision scalars: the inner
  // loop is hot, and float resolves the unit sphere to 1e-7, far below a pixel.
  const float m00 = static_cast<float>(M(0, 0)), m01 = static_cast<float>(M(0, 1)), m02 = static_cast<float>(M(0, 2)),
              m10 = static_cast<float>(M(1, 0)), m11 = static_cast<float>(M(1, 1)), m12 = static_cast<float>(M(1, 2)),
              m20 = static_cast<float>(M(2, 0)), m21 = static_cast<float>(M(2, 1)), m22 = static_cast<float>(M(2, 2));
  const float q0 = static_cast<float>(q.x()), q1 = static_cast<float>(q.y()), q2 = static_cast<float>(q.z());
  const float Cf = static_cast<float>(C);
  const Eigen::RowVector3d nl = to_light.transpose() * N, nh = half.transpose() * N;  // light·(N p), half·(N p)
  const float nl0 = static_cast<float>(nl(0)), nl1 = static_cast<float>(nl(1)), nl2 = static_cast<float>(nl(2));
  const float nh0 = static_cast<float>(nh(0)), nh1 = static_cast<float>(nh(1)), nh2 = static_cast<float>(nh(2));
  // |N p|² for p on the unit sphere is pᵀ (NᵀN) p: NᵀN = S⁻² is diagonal (Rf is a rotation).
  const float s0 = static_cast<float>(1.0 / (ax.x() * ax.x())), s1 = static_cast<float>(1.0 / (ax.y() * ax.y())),
              s2 = static_cast<float>(1.0 / (ax.z() * ax.z()));
  const float b0 = static_cast<float>(f.colour_bgr[0]), b1 = static_cast<float>(f.colour_bgr[1]),
              b2 = static_cast<float>(f.colour_bgr[2]);
  const float rpx = static_cast<float>(radius_px);
  const float ambient = light.ambient, direct = light.direct;
  const int id = static_cast<int>(f.id);
  // One pixel's shading, branch-free, written once for a SIMD vector type V (or
  // float): the vector lanes and the scalar tail compute the same operations in
  // the same order, so a pixel's value does not depend on where a row starts.
  // Returns the premultiplied colour (c0, c1, c2), the coverage alpha and hit
  // (1 where the ray meets the surface, 0 on the antialiased rim outside it).
  auto shade = [&](auto x, auto y, auto& c0, auto& c1, auto& c2, auto& alpha, auto& hit) {
    using V = std::decay_t<decltype(x)>;
    using L = Lanes<V>;
    const V zero = L::splat(0.0f), one = L::splat(1.0f);
    const V e0 = L::splat(m00) * x + L::splat(m01) * y + L::splat(m02);
    const V e1 = L::splat(m10) * x + L::splat(m11) * y + L::splat(m12);
    const V e2 = L::splat(m20) * x + L::splat(m21) * y + L::splat(m22);
    const V A = e0 * e0 + e1 * e1 + e2 * e2, B = L::splat(q0) * e0 + L::splat(q1) * e1 + L::splat(q2) * e2;
    const V inv_a = one / A;
    // Squared distance of the ray from the centre (rays pointing away: far).
    const V closest2 = L::select_gt(B, L::splat(-0.0f), L::splat(1e9f), L::splat(Cf + 1.0f) - B * B * inv_a);
    alpha = L::min(L::max((one - L::sqrt(L::max(zero, closest2))) * L::splat(rpx) + L::splat(0.5f), zero), one);
    const V disc = B * B - A * L::splat(Cf);
    hit = L::select_gt(disc, zero, one, zero);
    // Inside: the nearer root; on the rim just outside: the closest point, pushed
    // onto the surface.
    const V t = L::select_gt(disc, zero, (zero - B - L::sqrt(L::max(disc, zero))) * inv_a, (zero - B) * inv_a);
    V p0 = L::splat(q0) + t * e0, p1 = L::splat(q1) + t * e1, p2 = L::splat(q2) + t * e2;
    const V rim_scale = one / L::sqrt(L::max(p0 * p0 + p1 * p1 + p2 * p2, L::splat(1e-12f)));
    const V scale = L::select_gt(disc, zero, one, rim_scale);
    p0 = p0 * scale, p1 = p1 * scale, p2 = p2 * scale;
    const V inv_n = one / L::sqrt(L::splat(s0) * p0 * p0 + L::splat(s1) * p1 * p1 + L::splat(s2) * p2 * p2);
    const V lambert = L::max(zero, (L::splat(nl0) * p0 + L::splat(nl1) * p1 + L::splat(nl2) * p2) * inv_n);
    V spec = L::max(zero, (L::splat(nh0) * p0 + L::splat(nh1) * p1 + L::splat(nh2) * p2) * inv_n);
    for (int i = 0; i < 5; ++i) spec = spec * spec;  // ^32
    const V sh = L::splat(ambient) + L::splat(direct) * lambert;
    const V ks = L::splat(0.55f) * spec;
    const V d0 = L::splat(b0) * sh, d1 = L::splat(b1) * sh, d2 = L::splat(b2) * sh;
    c0 = alpha * (d0 + (L::splat(255.0f) - d0) * ks);
    c1 = alpha * (d1 + (L::splat(255.0f) - d1) * ks);
    c2 = alpha * (d2 + (L::splat(255.0f) - d2) * ks);
  };
  const std::size_t row_len = static_cast<std::size_t>(width_) + 4;
  for (auto* buf : {&fruit_row_c0_, &fruit_row_c1_, &fruit_row_c2_, &fruit_row_alpha_, &fruit_row_hit_})
    buf->resize(row_len);
  float* __restrict rc0 = fruit_row_c0_.data();
  float* __restrict rc1 = fruit_row_c1_.data();
  float* __restrict rc2 = fruit_row_c2_.data();
  float* __restrict ra = fruit_row_alpha_.data();
  float* __restrict rh = fruit_row_hit_.data();
  auto satf = [](float v) { return static_cast<std::uint8_t>(std::clamp(v + 0.5f, 0.0f, 255.0f)); };
  for (int v = box.y; v < box.y + box.height; ++v) {
    auto* out = img.ptr<cv::Vec3b>(v);
    std::int32_t* ids = truth ? truth->fruit_id.ptr<std::int32_t>(v) : nullptr;
    const float* ray = &rays_[static_cast<std::size_t>(v) * width_ * 2];
    // The silhouette is convex, so each row crosses it in one interval: find it
    // from both ends of the box in steps of kStep pixels (with a step's margin).
    constexpr int kStep = 4;
    auto closest2_at = [&](int u) {
      const float x = ray[2 * u], y = ray[2 * u + 1];
      const float e0 = m00 * x + m01 * y + m02, e1 = m10 * x + m11 * y + m12, e2 = m20 * x + m21 * y + m22;
      const float A = e0 * e0 + e1 * e1 + e2 * e2, B = q0 * e0 + q1 * e1 + q2 * e2;
      return B >= 0 ? 1e9f : Cf + 1.0f - B * B / A;
    };
    const float coarse_limit = static_cast<float>(std::pow(1.0 + (kStep + 2.0) / radius_px, 2));
    int u_begin = box.x, u_last = box.x + box.width - 1;
    while (u_begin + kStep <= u_last && closest2_at(u_begin + kStep) > coarse_limit) u_begin += kStep;
    while (u_last - kStep >= u_begin && closest2_at(u_last - kStep) > coarse_limit) u_last -= kStep;
    const int n = u_last - u_begin + 1;
    if (n <= 0) continue;
    const float* rr = ray + 2 * u_begin;
    int i = 0;
#if CV_SIMD128
    for (; i + 4 <= n; i += 4) {
      cv::v_float32x4 x, y, c0, c1, c2, alpha, hit;
      cv::v_load_deinterleave(rr + 2 * i, x, y);
      shade(x, y, c0, c1, c2, alpha, hit);
      cv::v_store(rc0 + i, c0), cv::v_store(rc1 + i, c1), cv::v_store(rc2 + i, c2);
      cv::v_store(ra + i, alpha), cv::v_store(rh + i, hit);
    }
#endif
    for (; i < n; ++i) shade(rr[2 * i], rr[2 * i + 1], rc0[i], rc1[i], rc2[i], ra[i], rh[i]);
    for (i = 0; i < n; ++i) {
      const float alpha = ra[i];
      if (!(alpha > 0.0f)) continue;
      auto& px = out[u_begin + i];
      const float keep = 1.0f - alpha;
      px[0] = satf(rc0[i] + keep * px[0]);
      px[1] = satf(rc1[i] + keep * px[1]);
      px[2] = satf(rc2[i] + keep * px[2]);
      if (ids != nullptr && rh[i] > 0.0f) ids[u_begin + i] = id;
    }
  }
}

void Renderer::render_cast_shadows(cv::Mat& img, const Eigen::Isometry3d& T_base_camera,
                                   std::span<const Fruit> fruits, const std::vector<Eigen::Vector3d>& centres,
                                   const Eigen::Vector3d& to_light, double shadow_factor) {
  // A belt point p is in a fruit's shadow when the line p + t·l meets the
  // ellipsoid |S⁻¹Rᵀ(x − c)| ≤ 1. With M = S⁻¹Rᵀ and d = M l the line's squared
  // distance from the unit sphere's centre is uᵀ(I − d̂d̂ᵀ)u, u = M(p − c): on the
  // belt plane, a quadratic form in p − p0 where p0 is the centre's shadow. So the
  // shadow is the ellipse ξᵀGξ ≤ 1, ξ = (p − p0)_xy, G = (MB)ᵀ(I − d̂d̂ᵀ)(MB).
  constexpr double kPenumbraM = 0.0015;  // the soft edge of a lamp's or the sun's shadow
  const double h = scene_.belt.height_m;
  const Eigen::Isometry3d T_camera_base = T_base_camera.inverse();
  struct Shadow {
    Eigen::Matrix2d G;
    Eigen::Vector2d p0_xy;
    cv::Rect box;
  };
  std::vector<Shadow> shadows;
  cv::Rect drawn;
  for (std::size_t i = 0; i < fruits.size(); ++i) {
    const Eigen::Vector3d& c = centres[i];
    if (c.z() <= h) continue;  // not above the belt: no shadow on it
    const Eigen::Matrix3d M = fruits[i].semi_axes_m.cwiseInverse().asDiagonal() * fruits[i].rotation().transpose();
    const Eigen::Vector3d d = (M * to_light).normalized();
    const Eigen::Matrix<double, 3, 2> MB = M.leftCols<2>();
    Shadow sh;
    sh.G = MB.transpose() * (Eigen::Matrix3d::Identity() - d * d.transpose()) * MB;
    const Eigen::Vector3d p0 = c + (h - c.z()) / to_light.z() * to_light;
    sh.p0_xy = p0.head<2>();
    const Eigen::Matrix2d Ginv = sh.G.inverse();
    // Half-extents along base x and y of the shadow with its soft edge, plus a margin.
    const double ex = std::sqrt(Ginv(0, 0)) + 2 * kPenumbraM, ey = std::sqrt(Ginv(1, 1)) + 2 * kPenumbraM;
    std::vector<Eigen::Vector3d> corners;
    for (double sx : {-1.0, 1.0})
      for (double sy : {-1.0, 1.0}) corners.push_back(p0 + Eigen::Vector3d(sx * ex, sy * ey, 0.0));
    if (!pixel_box(T_camera_base, corners, sh.box)) continue;
    drawn = drawn.empty() ? sh.box : (drawn | sh.box);
    shadows.push_back(sh);
  }
  if (drawn.empty()) return;
  if (cast_cover_.size() != cv::Size(width_, height_)) cast_cover_.create(height_, width_, CV_8U);
  cast_cover_(drawn).setTo(0);
  for (const Shadow& sh : shadows) {
    const PlaneMap m = plane_map(T_base_camera, h, Eigen::Vector2d::UnitX(), Eigen::Vector2d::UnitY(), sh.p0_xy);
    // ρ = √(ξᵀGξ) is 1 on the outline; (1 − ρ)·radius is about the distance inside it.
    const double radius_m = 1.0 / std::sqrt(std::sqrt(sh.G.determinant()));
    const float edge = static_cast<float>(radius_m / kPenumbraM);
    const float rho2_max = std::pow(1.0f + 0.5f / edge, 2.0f);  // beyond: no coverage
    // Single precision, 4 pixels a step: ξ is within a few tenths of a metre, so
    // float resolves it to well under a µm.
    const float rz0 = static_cast<float>(m.rz0), rz1 = static_cast<float>(m.rz1), rz2 = static_cast<float>(m.rz2);
    const float ra0 = static_cast<float>(m.ra0), ra1 = static_cast<float>(m.ra1), ra2 = static_cast<float>(m.ra2);
    const float rb0 = static_cast<float>(m.rb0), rb1 = static_cast<float>(m.rb1), rb2 = static_cast<float>(m.rb2);
    const float num = static_cast<float>(m.num), oa = static_cast<float>(m.oa), ob = static_cast<float>(m.ob);
    const float g00 = static_cast<float>(sh.G(0, 0)), g01 = static_cast<float>(2.0 * sh.G(0, 1)),
                g11 = static_cast<float>(sh.G(1, 1));
    // Coverage in [0, 1] of a pixel by the shadow (0 where its ray misses the plane).
    auto coverage = [&](auto x, auto y) {
      using V = std::decay_t<decltype(x)>;
      using L = Lanes<V>;
      const V zero = L::splat(0.0f), one = L::splat(1.0f);
      const V lambda = L::splat(num) / (L::splat(rz0) * x + L::splat(rz1) * y + L::splat(rz2));
      const V a = L::splat(oa) + lambda * (L::splat(ra0) * x + L::splat(ra1) * y + L::splat(ra2));
      const V b = L::splat(ob) + lambda * (L::splat(rb0) * x + L::splat(rb1) * y + L::splat(rb2));
      const V rho2 = L::min(L::splat(g00) * a * a + L::splat(g01) * a * b + L::splat(g11) * b * b, L::splat(rho2_max));
      const V k = L::min(L::max((one - L::sqrt(rho2)) * L::splat(edge) + L::splat(0.5f), zero), one);
      return L::select_gt(lambda, zero, k, zero);
    };
    shadow_cover_row_.resize(static_cast<std::size_t>(sh.box.width) + 4);
    float* __restrict kk = shadow_cover_row_.data();
    for (int v = sh.box.y; v < sh.box.y + sh.box.height; ++v) {
      const float* ray = &rays_[(static_cast<std::size_t>(v) * width_ + sh.box.x) * 2];
      auto* cover = cast_cover_.ptr<std::uint8_t>(v) + sh.box.x;
      const int n = sh.box.width;
      int i = 0;
#if CV_SIMD128
      for (; i + 4 <= n; i += 4) {
        cv::v_float32x4 x, y;
        cv::v_load_deinterleave(ray + 2 * i, x, y);
        cv::v_store(kk + i, coverage(x, y));
      }
#endif
      for (; i < n; ++i) kk[i] = coverage(ray[2 * i], ray[2 * i + 1]);
      for (i = 0; i < n; ++i)
        if (kk[i] > 0.0f) cover[i] = std::max(cover[i], static_cast<std::uint8_t>(255.0f * kk[i] + 0.5f));
    }
  }
  // One darkening per pixel, however many shadows overlap there: × (1 − lost·cover), ×256.
  std::array<int, 256> keep256{};
  for (int c = 0; c < 256; ++c)
    keep256[static_cast<std::size_t>(c)] =
        static_cast<int>(std::lround(256.0 * (1.0 - (1.0 - shadow_factor) * c / 255.0)));
  for (int v = drawn.y; v < drawn.y + drawn.height; ++v) {
    const auto* cover = cast_cover_.ptr<std::uint8_t>(v);
    auto* out = img.ptr<cv::Vec3b>(v);
    for (int u = drawn.x; u < drawn.x + drawn.width; ++u) {
      if (cover[u] == 0) continue;
      const int k = keep256[cover[u]];
      for (int ch = 0; ch < 3; ++ch) out[u][ch] = static_cast<std::uint8_t>((out[u][ch] * k + 128) >> 8);
    }
  }
}

void Renderer::finish_frame(cv::Mat& img, double gain, std::uint64_t frame_index, const Eigen::Vector2d& blur_px) {
  // Motion blur: a box along the belt's image direction, split into its u and v
  // extents (the belt runs close to an image axis from the look pose).
  auto box_kernel = [](double len) {
    len = std::max(1.0, len);
    const int half = static_cast<int>(std::ceil(0.5 * len - 0.5));
    cv::Mat k(2 * half + 1, 1, CV_32F);
    for (int i = -half; i <= half; ++i) {
      const double lo = std::max(i - 0.5, -0.5 * len), hi = std::min(i + 0.5, 0.5 * len);
      k.at<float>(i + half) = static_cast<float>(std::max(0.0, hi - lo) / len);
    }
    return k;
  };
  if (std::fabs(blur_px.x()) > 1.0 || std::fabs(blur_px.y()) > 1.0) {
    const cv::Mat kx = box_kernel(std::fabs(blur_px.x())), ky = box_kernel(std::fabs(blur_px.y()));
    cv::sepFilter2D(img, blur_tmp_, -1, kx, ky, cv::Point(-1, -1), 0, cv::BORDER_REPLICATE);
    std::swap(img, blur_tmp_);
  }
  const int g = static_cast<int>(std::lround(gain * 256.0));
  cv::Mat lut(1, 256, CV_8U);
  for (int i = 0; i < 256; ++i) lut.at<std::uint8_t>(i) = static_cast<std::uint8_t>(std::min(255, (i * g + 128) >> 8));
  cv::LUT(img, lut, img);
  if (noise_pos_.empty()) return;
  // A different window of the noise table for every (seed, frame index, row).
  std::seed_seq seq{seed_, static_cast<std::uint32_t>(frame_index), static_cast<std::uint32_t>(frame_index >> 32)};
  std::mt19937 rng(seq);
  const int row_bytes = width_ * 3;
  for (int v = 0; v < height_; ++v) {
    const std::size_t offset = rng() % kNoiseTableBytes;
    std::uint8_t* __restrict px = img.ptr<std::uint8_t>(v);
    const std::uint8_t* __restrict pos = &noise_pos_[offset];
    const std::uint8_t* __restrict neg = &noise_neg_[offset];
    int i = 0;
#if CV_SIMD128
    for (; i + 16 <= row_bytes; i += 16)  // saturating byte arithmetic
      cv::v_store(px + i, (cv::v_load(px + i) + cv::v_load(pos + i)) - cv::v_load(neg + i));
#endif
    for (; i < row_bytes; ++i)
      px[i] = static_cast<std::uint8_t>(std::clamp(static_cast<int>(px[i]) + pos[i] - neg[i], 0, 255));
  }
}

void Renderer::render_into(cv::Mat& out, const World& world, const Eigen::Isometry3d& T_base_flange, double t_s,
                           std::uint64_t frame_index, RenderTruth* truth) {
  render_into(out, world.fruits(), world.time_s(), T_base_flange, t_s, frame_index, truth);
}

void Renderer::render_into(cv::Mat& out, std::span<const Fruit> fruits, double world_time_s,
                           const Eigen::Isometry3d& T_base_flange, double t_s, std::uint64_t frame_index,
                           RenderTruth* truth) {
  if (!T_base_flange.matrix().allFinite() || !std::isfinite(t_s))
    throw InputError(fmt::format("Renderer::render: flange pose and time must be finite (t = {} s)", t_s));
  if (out.rows != height_ || out.cols != width_ || out.type() != CV_8UC3 || !out.isContinuous())
    out.create(height_, width_, CV_8UC3);
  if (truth != nullptr) {
    truth->fruit_id.create(height_, width_, CV_32SC1);
    truth->fruit_id.setTo(0);
  }
  const Eigen::Isometry3d T_base_camera = T_base_flange * T_flange_camera_;
  render_belt(out, T_base_camera, scene_.belt.speed_m_s * t_s);  // World::belt_travel_m
  if (scene_.checkerboard.enabled) render_checkerboard(out, T_base_camera);
  // Far fruit first, so nearer ones cover them.
  const Eigen::Isometry3d T_camera_base = T_base_camera.inverse();
  std::vector<std::pair<double, std::size_t>> order;
  std::vector<Eigen::Vector3d> centres(fruits.size());
  for (std::size_t i = 0; i < fruits.size(); ++i) {
    centres[i] = fruits[i].position_m + fruits[i].velocity_m_s * (t_s - world_time_s);
    order.push_back({(T_camera_base * centres[i]).norm(), i});
  }
  std::sort(order.begin(), order.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  FruitLighting light{kLightDir};
  if (const auto& hard = scene_.lighting.hard_light) {
    const Eigen::Vector3d to_light = hard->direction_at(t_s);
    // Everything drawn so far is horizontal (belt, rails, floor, a board lying on
    // the belt): lit at the light's elevation. The texture holds unit brightness.
    const double belt_lit = hard->ambient + (1.0 - hard->ambient) * to_light.z();
    cv::Mat lut(1, 256, CV_8U);
    for (int i = 0; i < 256; ++i) lut.at<std::uint8_t>(i) = sat(i * belt_lit);
    cv::LUT(out, lut, out);
    // All shadows before any fruit: a shadow falls on the belt, never over a fruit.
    render_cast_shadows(out, T_base_camera, fruits, centres, to_light, hard->ambient / belt_lit);
    // No soft contact shadow pushed along the light: the cast shadow is that shadow.
    light = {to_light, static_cast<float>(hard->ambient), static_cast<float>(1.0 - hard->ambient), 0.0};
  }
  for (const auto& [dist, i] : order) render_fruit(out, T_base_camera, fruits[i], centres[i], truth, light);
  finish_frame(out, scene_.lighting.gain_at(t_s), frame_index, blur_vector_px(T_base_flange));
}

cv::Mat Renderer::render(const World& world, const Eigen::Isometry3d& T_base_flange, double t_s,
                         std::uint64_t frame_index, RenderTruth* truth) {
  cv::Mat out;
  render_into(out, world, T_base_flange, t_s, frame_index, truth);
  return out;
}

}  // namespace softpick::sim
