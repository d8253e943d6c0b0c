#include "support/synthetic_stereo.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>

namespace softpick::testing {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kDegToRad = std::numbers::pi / 180.0;

// ---- solid texture -----------------------------------------------------------

std::uint32_t hash3(int x, int y, int z, std::uint32_t seed) {
  std::uint32_t h = seed * 0x9E3779B1u;
  h ^= static_cast<std::uint32_t>(x) * 0x85EBCA77u;
  h = (h << 13) | (h >> 19);
  h ^= static_cast<std::uint32_t>(y) * 0xC2B2AE3Du;
  h = (h << 11) | (h >> 21);
  h ^= static_cast<std::uint32_t>(z) * 0x27D4EB2Fu;
  h ^= h >> 15;
  h *= 0x2C1B3C6Du;
  h ^= h >> 12;
  h *= 0x297A2D39u;
  h ^= h >> 15;
  return h;
}

double lattice(int x, int y, int z, std::uint32_t seed) {
  return hash3(x, y, z, seed) * (2.0 / 4294967295.0) - 1.0;
}

double smooth(double t) { return t * t * (3 - 2 * t); }

/// Value noise in [-1, 1] with lattice spacing 1, smooth between lattice points.
double value_noise(const Eigen::Vector3d& p, std::uint32_t seed) {
  const double fx = std::floor(p.x()), fy = std::floor(p.y()), fz = std::floor(p.z());
  const int x = static_cast<int>(fx), y = static_cast<int>(fy), z = static_cast<int>(fz);
  const double tx = smooth(p.x() - fx), ty = smooth(p.y() - fy), tz = smooth(p.z() - fz);
  double c[2][2];
  for (int dz = 0; dz < 2; ++dz)
    for (int dy = 0; dy < 2; ++dy) {
      const double a = lattice(x, y + dy, z + dz, seed), b = lattice(x + 1, y + dy, z + dz, seed);
      c[dz][dy] = a + (b - a) * tx;
    }
  const double l0 = c[0][0] + (c[0][1] - c[0][0]) * ty, l1 = c[1][0] + (c[1][1] - c[1][0]) * ty;
  return l0 + (l1 - l0) * tz;
}

/// Brightness factor and a slight hue change of the peel at material point m [mm].
struct Peel {
  double brightness = 1, green = 1;
};

Peel peel(const Eigen::Vector3d& m_mm, std::uint32_t seed, double contrast) {
  // Octaves from 0.8 mm (finer than a pixel at 320 × 240: the supersampling turns it
  // into grain) to 8 mm mottling; block matching needs the middle ones.
  const double n = 0.45 * value_noise(m_mm / 0.8, seed) + 0.4 * value_noise(m_mm / 1.7, seed + 1) +
                   0.3 * value_noise(m_mm / 3.5, seed + 2) + 0.2 * value_noise(m_mm / 8.0, seed + 3);
  // Pores: small dark dimples where a fine noise peaks.
  const double pore = value_noise(m_mm / 1.1, seed + 4);
  const double dimple = std::clamp((pore - 0.45) / 0.3, 0.0, 1.0);
  Peel out;
  out.brightness = std::max(0.05, (1.0 + contrast * n) * (1.0 - 0.35 * dimple));
  out.green = 1.0 + 0.08 * value_noise(m_mm / 6.0, seed + 5);
  return out;
}

// ---- scene ---------------------------------------------------------------------

struct Box {
  Eigen::Vector3d lo, hi;
};

enum class Hit { none, fruit, finger, distractor };

struct RayHit {
  Hit what = Hit::none;
  double t = kInf;  // = camera z, the ray's direction has z = 1 in the camera frame
  Eigen::Vector3d p{0, 0, 0};
  Eigen::Vector3d normal{0, 0, 0};
  int index = 0;  // distractor index
};

class Scene {
 public:
  explicit Scene(const StereoSceneParams& p) : p_(p) {
    const double yaw = p.view_yaw_deg * kDegToRad;
    const Eigen::Vector3d z(-std::sin(yaw), 0, std::cos(yaw)), y(0, 1, 0);
    const Eigen::Vector3d x = y.cross(z);
    R_.col(0) = x;
    R_.col(1) = y;
    R_.col(2) = z;
    left_centre_ = -p.distance_m * z;
    right_centre_ = left_centre_ + p.baseline_m * x;
    light_ = (-z - 0.3 * x - 0.4 * y).normalized();
    const double s = p.squeeze_mm * 1e-3, ax = p.semi_axes_m.x();
    if (p.fingers) {
      const FingerSpec& f = p.finger;
      boxes_.push_back({{ax - s, -f.pad_half_height_m, -f.pad_half_depth_m},
                        {ax - s + f.thickness_m, f.pad_half_height_m, f.pad_half_depth_m}});
      boxes_.push_back({{-ax + s - f.thickness_m, -f.pad_half_height_m, -f.pad_half_depth_m},
                        {-ax + s, f.pad_half_height_m, f.pad_half_depth_m}});
    }
    cos_dent_ = std::cos(p.dent_half_angle_deg * kDegToRad);
  }

  const Eigen::Matrix3d& R() const { return R_; }
  const Eigen::Vector3d& centre(bool right) const { return right ? right_centre_ : left_centre_; }

  double dent(const Eigen::Vector3d& u) const {
    auto w = [&](double c) {
      if (c <= cos_dent_) return 0.0;
      const double t = (c - cos_dent_) / (1.0 - cos_dent_);
      return t * t;
    };
    return p_.squeeze_mm * 1e-3 * (w(u.x()) + w(-u.x()));
  }

  /// Signed: > 0 outside the (indented) fruit.
  double fruit_field(const Eigen::Vector3d& q) const {
    const double r = q.norm();
    if (r < 1e-9) return -1;
    const Eigen::Vector3d u = q / r;
    const Eigen::Vector3d a = p_.semi_axes_m;
    const double rho = 1.0 / std::sqrt((u.x() / a.x()) * (u.x() / a.x()) + (u.y() / a.y()) * (u.y() / a.y()) +
                                       (u.z() / a.z()) * (u.z() / a.z()));
    return r - (rho - dent(u));
  }

  RayHit cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d) const {
    RayHit best;
    fruit(o, d, best);
    for (std::size_t i = 0; i < boxes_.size(); ++i) box(o, d, boxes_[i], best);
    for (std::size_t i = 0; i < p_.distractors.size(); ++i) sphere(o, d, p_.distractors[i], static_cast<int>(i), best);
    return best;
  }

  cv::Vec3d shade(const RayHit& h) const {
    switch (h.what) {
      case Hit::none:
        return p_.background_bgr;
      case Hit::finger: {
        const double k = 0.5 + 0.5 * std::max(0.0, h.normal.dot(light_));
        return p_.finger_bgr * k;
      }
      case Hit::fruit:
      case Hit::distractor: {
        const Eigen::Vector3d c =
            h.what == Hit::fruit ? Eigen::Vector3d::Zero() : p_.distractors[static_cast<std::size_t>(h.index)].centre_m;
        // Material coordinates on a 35 mm sphere: the texture follows the surface when it is
        // indented (radially), and each distractor has its own patch of peel.
        const double patch = h.what == Hit::fruit ? 0.0 : 100.0 * (h.index + 1);
        const Eigen::Vector3d m_mm = (h.p - c).normalized() * 35.0 + patch * Eigen::Vector3d::Ones();
        const Peel pe = peel(m_mm, p_.seed * 7919u + 11u, p_.texture_contrast);
        const double k = (0.4 + 0.6 * std::max(0.0, h.normal.dot(light_))) * pe.brightness;
        return {p_.fruit_bgr[0] * k, p_.fruit_bgr[1] * k * pe.green, p_.fruit_bgr[2] * k};
      }
    }
    return p_.background_bgr;
  }

 private:
  void fruit(const Eigen::Vector3d& o, const Eigen::Vector3d& d, RayHit& best) const {
    const Eigen::Vector3d a = p_.semi_axes_m;
    const Eigen::Vector3d os = o.cwiseQuotient(a), ds = d.cwiseQuotient(a);
    const double A = ds.squaredNorm(), B = 2 * os.dot(ds), C = os.squaredNorm() - 1;
    const double disc = B * B - 4 * A * C;
    if (disc <= 0) return;
    const double t_in = (-B - std::sqrt(disc)) / (2 * A), t_out = (-B + std::sqrt(disc)) / (2 * A);
    if (t_in <= 0 || t_in >= best.t) return;
    // The indented fruit lies inside its ellipsoid: from the entry, sphere-trace
    // on the radial distance (a safe step at 0.6 of it: the dent's slopes are
    // gentle), then bisect the last step.
    const double dn = d.norm();
    double t0 = t_in, t1 = t_in;
    double f = fruit_field(o + t1 * d);
    if (f > 1e-9) {
      bool inside = false;
      while (t1 < t_out) {
        t0 = t1;
        t1 += std::max(0.6 * f, 2e-5) / dn;
        f = fruit_field(o + t1 * d);
        if (f <= 1e-9) {
          inside = true;
          break;
        }
      }
      if (!inside) return;
      for (int i = 0; i < 40; ++i) {
        const double tm = 0.5 * (t0 + t1);
        (fruit_field(o + tm * d) > 0 ? t0 : t1) = tm;
      }
      t1 = 0.5 * (t0 + t1);
    }
    if (t1 >= best.t) return;
    best.what = Hit::fruit;
    best.t = t1;
    best.p = o + t1 * d;
    const double e = 1e-6;
    Eigen::Vector3d g;
    for (int i = 0; i < 3; ++i) {
      Eigen::Vector3d h = Eigen::Vector3d::Zero();
      h[i] = e;
      g[i] = fruit_field(best.p + h) - fruit_field(best.p - h);
    }
    best.normal = g.normalized();
    best.index = 0;
  }

  static void box(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Box& b, RayHit& best) {
    double t_near = -kInf, t_far = kInf;
    int axis = 0;
    double sign = 0;
    for (int i = 0; i < 3; ++i) {
      if (std::abs(d[i]) < 1e-15) {
        if (o[i] < b.lo[i] || o[i] > b.hi[i]) return;
        continue;
      }
      double t_a = (b.lo[i] - o[i]) / d[i], t_b = (b.hi[i] - o[i]) / d[i];
      double face = -1;  // entering through the lo face: normal −axis
      if (t_a > t_b) {
        std::swap(t_a, t_b);
        face = 1;
      }
      if (t_a > t_near) {
        t_near = t_a;
        axis = i;
        sign = face;
      }
      t_far = std::min(t_far, t_b);
    }
    if (t_near > t_far || t_near <= 0 || t_near >= best.t) return;
    best.what = Hit::finger;
    best.t = t_near;
    best.p = o + t_near * d;
    best.normal = Eigen::Vector3d::Zero();
    best.normal[axis] = sign;
  }

  static void sphere(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const DistractorSphere& s, int index,
                     RayHit& best) {
    const Eigen::Vector3d oc = o - s.centre_m;
    const double A = d.squaredNorm(), B = 2 * oc.dot(d), C = oc.squaredNorm() - s.radius_m * s.radius_m;
    const double disc = B * B - 4 * A * C;
    if (disc <= 0) return;
    const double t = (-B - std::sqrt(disc)) / (2 * A);
    if (t <= 0 || t >= best.t) return;
    best.what = Hit::distractor;
    best.t = t;
    best.p = o + t * d;
    best.normal = (best.p - s.centre_m).normalized();
    best.index = index;
  }

  const StereoSceneParams& p_;
  Eigen::Matrix3d R_;
  Eigen::Vector3d left_centre_, right_centre_, light_;
  std::vector<Box> boxes_;
  double cos_dent_ = 0.5;
};

cv::Mat render_view(const Scene& scene, const StereoSceneParams& p, bool right, double cx, double cy,
                    std::uint32_t purpose) {
  cv::Mat out(p.height_px, p.width_px, CV_8UC3);
  const int ss = std::max(1, p.supersampling);
  std::seed_seq seq{p.seed, purpose, 0x57e7u};
  std::mt19937 rng(seq);
  std::normal_distribution<double> noise(0.0, p.noise_sigma);
  const Eigen::Vector3d o = scene.centre(right);
  for (int v = 0; v < p.height_px; ++v)
    for (int u = 0; u < p.width_px; ++u) {
      cv::Vec3d sum(0, 0, 0);
      for (int sy = 0; sy < ss; ++sy)
        for (int sx = 0; sx < ss; ++sx) {
          const double du = (sx + 0.5) / ss - 0.5, dv = (sy + 0.5) / ss - 0.5;
          const Eigen::Vector3d d = scene.R() * Eigen::Vector3d((u + du - cx) / p.focal_px, (v + dv - cy) / p.focal_px, 1);
          sum += scene.shade(scene.cast(o, d));
        }
      sum *= 1.0 / (ss * ss);
      cv::Vec3b& px = out.at<cv::Vec3b>(v, u);
      for (int c = 0; c < 3; ++c)
        px[c] = cv::saturate_cast<uchar>(sum[c] + (p.noise_sigma > 0 ? noise(rng) : 0.0));
    }
  return out;
}

}  // namespace

SyntheticStereo render_stereo(const StereoSceneParams& p) {
  const Scene scene(p);
  SyntheticStereo out;
  out.focal_px = p.focal_px;
  out.baseline_m = p.baseline_m;
  out.cx_px = (p.width_px - 1) / 2.0;
  out.cy_px = (p.height_px - 1) / 2.0;
  out.T_object_camera.linear() = scene.R();
  out.T_object_camera.translation() = scene.centre(false);
  out.left = render_view(scene, p, false, out.cx_px, out.cy_px, 1);
  out.right = render_view(scene, p, true, out.cx_px, out.cy_px, 2);

  const cv::Size size(p.width_px, p.height_px);
  out.depth_m = cv::Mat(size, CV_64F, cv::Scalar(kInf));
  out.point_m = cv::Mat(size, CV_64FC3, cv::Scalar(kNaN, kNaN, kNaN));
  out.indentation_mm = cv::Mat(size, CV_64F, cv::Scalar(kNaN));
  out.disparity_px = cv::Mat(size, CV_32F, cv::Scalar(std::numeric_limits<float>::infinity()));
  out.fruit_mask = cv::Mat::zeros(size, CV_8U);
  out.finger_mask = cv::Mat::zeros(size, CV_8U);
  out.distractor_mask = cv::Mat::zeros(size, CV_8U);
  out.right_fruit_mask = cv::Mat::zeros(size, CV_8U);
  int u0 = p.width_px, v0 = p.height_px, u1 = -1, v1 = -1;
  for (int v = 0; v < p.height_px; ++v)
    for (int u = 0; u < p.width_px; ++u) {
      const Eigen::Vector3d d = scene.R() * Eigen::Vector3d((u - out.cx_px) / p.focal_px, (v - out.cy_px) / p.focal_px, 1);
      const RayHit h = scene.cast(scene.centre(false), d);
      if (scene.cast(scene.centre(true), d).what == Hit::fruit) out.right_fruit_mask.at<uchar>(v, u) = 255;
      if (h.what == Hit::finger) out.finger_mask.at<uchar>(v, u) = 255;
      if (h.what == Hit::distractor) out.distractor_mask.at<uchar>(v, u) = 255;
      if (h.what != Hit::fruit) continue;
      out.fruit_mask.at<uchar>(v, u) = 255;
      out.depth_m.at<double>(v, u) = h.t;
      out.point_m.at<cv::Vec3d>(v, u) = cv::Vec3d(h.p.x(), h.p.y(), h.p.z());
      const double ind = scene.dent(h.p.normalized()) * 1e3;
      out.indentation_mm.at<double>(v, u) = ind;
      out.max_visible_indentation_mm = std::max(out.max_visible_indentation_mm, ind);
      out.disparity_px.at<float>(v, u) = static_cast<float>(p.focal_px * p.baseline_m / h.t);
      u0 = std::min(u0, u);
      v0 = std::min(v0, v);
      u1 = std::max(u1, u);
      v1 = std::max(v1, v);
    }
  if (u1 >= 0) out.fruit_box = cv::Rect(u0, v0, u1 - u0 + 1, v1 - v0 + 1);
  return out;
}

}  // namespace softpick::testing
