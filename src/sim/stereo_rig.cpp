#include "softpick/sim/stereo_rig.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string_view>

#include "softpick/core/errors.hpp"

namespace softpick::sim {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
/// Texels along a cube-map face edge: ≈ 0.27 mm on a 70 mm fruit at a face's
/// centre, against ≈ 0.4 mm per pixel at the default standoff, so the skin's
/// features (blurred over 2 texels and more) are resolved, not aliased.
constexpr int kSkinTexels = 256;
/// Noise windows start anywhere in the first kNoiseSlack bytes of the table, so
/// successive frames and the two cameras get different noise from one table.
constexpr std::size_t kNoiseSlack = std::size_t{1} << 16;

void require(bool ok, std::string_view what, double value, std::string_view expected) {
  if (!ok) throw InputError(fmt::format("stereo rig: {} = {} must be {}", what, value, expected));
}

void validate(const StereoRigSpec& s) {
  require(s.width_px > 0 && s.width_px <= 8192, "width_px", s.width_px, "in (0, 8192]");
  require(s.height_px > 0 && s.height_px <= 8192, "height_px", s.height_px, "in (0, 8192]");
  require(std::isfinite(s.focal_px) && s.focal_px > 0, "focal_px", s.focal_px, "finite and > 0");
  require(std::isfinite(s.cx_px), "cx_px", s.cx_px, "finite");
  require(std::isfinite(s.cy_px), "cy_px", s.cy_px, "finite");
  require(std::isfinite(s.baseline_m) && s.baseline_m > 0 && s.baseline_m < 1, "baseline_m", s.baseline_m,
          "in (0, 1)");
  require(std::isfinite(s.standoff_m) && s.standoff_m > 0.05 && s.standoff_m < 5, "standoff_m", s.standoff_m,
          "in (0.05, 5)");
  require(std::isfinite(s.toe_in_deg) && s.toe_in_deg >= 0 && s.toe_in_deg <= 10, "toe_in_deg", s.toe_in_deg,
          "in [0, 10]");
  require(std::isfinite(s.view_yaw_deg) && std::abs(s.view_yaw_deg) <= 80, "view_yaw_deg", s.view_yaw_deg,
          "in [-80, 80]");
  require(std::isfinite(s.grasp_point_m), "grasp_point_m", s.grasp_point_m, "finite");
  require(s.ambient >= 0 && s.ambient <= 1, "ambient", s.ambient, "in [0, 1]");
  require(std::isfinite(s.noise_sigma) && s.noise_sigma >= 0 && s.noise_sigma <= 50, "noise_sigma", s.noise_sigma,
          "in [0, 50]");
  require(s.to_light_gripper.allFinite() && s.to_light_gripper.norm() > 1e-9, "|to_light_gripper|",
          s.to_light_gripper.norm(), "finite and > 0");
  const auto& f = s.fingers;
  require(std::isfinite(f.width_m) && f.width_m > 0, "fingers.width_m", f.width_m, "finite and > 0");
  require(std::isfinite(f.thickness_m) && f.thickness_m > 0, "fingers.thickness_m", f.thickness_m, "finite and > 0");
  require(std::isfinite(f.wrap_m) && f.wrap_m >= 0, "fingers.wrap_m", f.wrap_m, "finite and >= 0");
  require(std::isfinite(f.dent_half_angle_deg) && f.dent_half_angle_deg >= 0 && f.dent_half_angle_deg <= 80,
          "fingers.dent_half_angle_deg", f.dent_half_angle_deg, "in [0, 80] (0: flat contact faces)");
  require(std::isfinite(f.above_centre_m) && std::isfinite(f.below_centre_m) &&
              f.above_centre_m + f.below_centre_m > 0,
          "fingers.above_centre_m + below_centre_m", f.above_centre_m + f.below_centre_m, "finite and > 0");
  for (int c = 0; c < 3; ++c) {
    require(std::isfinite(f.colour_bgr[c]), "fingers.colour_bgr", f.colour_bgr[c], "finite");
    require(std::isfinite(s.background_bgr[c]), "background_bgr", s.background_bgr[c], "finite");
  }
}

void validate(const FruitSqueezeModel& m) {
  require(std::isfinite(m.damage_squeeze_mm) && m.damage_squeeze_mm > 0, "damage_squeeze_mm", m.damage_squeeze_mm,
          "finite and > 0");
  require(m.max_squeeze_fraction > 0 && m.max_squeeze_fraction < 0.9, "max_squeeze_fraction",
          m.max_squeeze_fraction, "in (0, 0.9)");
}

inline std::uint8_t sat(double v) { return static_cast<std::uint8_t>(std::clamp(v + 0.5, 0.0, 255.0)); }

struct Box {
  Eigen::Vector3d lo, hi;
};

/// The scene of one render in G: the fruit (its free ellipsoid, clipped at
/// x = centre ± clip) and the two finger boxes.
struct HeldGeometry {
  Eigen::Vector3d centre;
  Eigen::Vector3d semi;      // free semi-axes
  Eigen::Vector3d inv_semi;
  double clip = 0;           // half-width between the contact planes (at the contacts, for a soft dent)
  double squeeze_m = 0;
  double cos_dent = 2;       // cos of the soft dent's half-angle; > 1: flat contact faces
  std::array<Box, 2> fingers;  // [0] at +x
  bool fingers_visible = true;
  Eigen::Vector3d to_light;  // unit
};

HeldGeometry held_geometry(const StereoRigSpec& spec, const HeldFruitState& f) {
  require(std::isfinite(f.diameter_m) && f.diameter_m >= 0.005 && f.diameter_m <= 0.3, "fruit diameter_m",
          f.diameter_m, "in [0.005, 0.3]");
  require(std::isfinite(f.height_m) && f.height_m >= 0 && f.height_m <= 0.4, "fruit height_m", f.height_m,
          "in [0, 0.4] (0 = 0.95 × diameter)");
  const double radius_mm = f.diameter_m * 500;
  require(std::isfinite(f.squeeze_mm) && f.squeeze_mm >= 0 && f.squeeze_mm <= 0.6 * radius_mm, "fruit squeeze_mm",
          f.squeeze_mm, fmt::format("in [0, 0.6 × radius = {:.1f}]", 0.6 * radius_mm));
  require(f.centre_offset_m.allFinite(), "|fruit centre_offset_m|", f.centre_offset_m.norm(), "finite");
  for (int c = 0; c < 3; ++c) require(std::isfinite(f.colour_bgr[c]), "fruit colour_bgr", f.colour_bgr[c], "finite");

  HeldGeometry g;
  g.centre = Eigen::Vector3d(0, 0, spec.grasp_point_m) + f.centre_offset_m;
  const double height_m = f.height_m > 0 ? f.height_m : 0.95 * f.diameter_m;
  g.semi = Eigen::Vector3d(f.diameter_m / 2, f.diameter_m / 2, height_m / 2);
  g.inv_semi = g.semi.cwiseInverse();
  g.clip = g.semi.x() - f.squeeze_mm * 1e-3;
  g.squeeze_m = f.squeeze_mm * 1e-3;
  const auto& fs = spec.fingers;
  if (fs.dent_half_angle_deg > 0) g.cos_dent = std::cos(fs.dent_half_angle_deg * M_PI / 180);
  g.fingers_visible = fs.visible;
  for (int side = 0; side < 2; ++side) {
    const double sign = side == 0 ? 1.0 : -1.0;
    const double inner = g.centre.x() + sign * (g.clip - fs.wrap_m);
    const double outer = g.centre.x() + sign * (g.clip + fs.thickness_m);
    Box& b = g.fingers[side];
    b.lo = Eigen::Vector3d(std::min(inner, outer), g.centre.y() - fs.width_m / 2, g.centre.z() - fs.above_centre_m);
    b.hi = Eigen::Vector3d(std::max(inner, outer), g.centre.y() + fs.width_m / 2, g.centre.z() + fs.below_centre_m);
  }
  g.to_light = spec.to_light_gripper.normalized();
  return g;
}

/// The soft dent's weight towards unit direction u (from the fruit's centre): 1 at
/// either contact, 0 beyond the half-angle.
inline double dent_weight(const HeldGeometry& g, const Eigen::Vector3d& u) {
  const double c = std::abs(u.x());
  if (c <= g.cos_dent) return 0;
  const double w = (c - g.cos_dent) / (1 - g.cos_dent);
  return w * w;
}

/// Radial signed distance to the softly dented fruit at rel = p − centre: > 0 outside.
inline double dented_field(const HeldGeometry& g, const Eigen::Vector3d& rel) {
  const double r = rel.norm();
  if (r < 1e-9) return -1;
  const Eigen::Vector3d u = rel / r;
  const double rho = 1.0 / u.cwiseProduct(g.inv_semi).norm();
  return r - (rho - g.squeeze_m * dent_weight(g, u));
}

/// Where the ray o + t·d (t > 0) is inside the clipped fruit: [t_in, t_out], and
/// whether it enters through a flat contact face (or a soft dent's core).
inline bool fruit_interval(const HeldGeometry& g, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double& t_in,
                           double& t_out, bool& on_face) {
  const Eigen::Vector3d rel = o - g.centre;
  const Eigen::Vector3d q = rel.cwiseProduct(g.inv_semi), e = d.cwiseProduct(g.inv_semi);
  const double a = e.squaredNorm(), b = q.dot(e), c = q.squaredNorm() - 1.0;
  const double disc = b * b - a * c;
  if (disc <= 0) return false;
  const double root = std::sqrt(disc);
  double e0 = (-b - root) / a, e1 = (-b + root) / a;
  if (g.cos_dent <= 1) {
    // The dented fruit lies inside its ellipsoid: sphere-trace from the entry on
    // the radial distance (steps of 0.6 of it: the dent's slopes are gentle),
    // then bisect the last step.
    if (!(e0 > 0)) return false;
    const double dn = d.norm();
    double t0 = e0, t1 = e0, f = dented_field(g, rel + t1 * d);
    if (f > 1e-9) {
      bool inside = false;
      while (t1 < e1) {
        t0 = t1;
        t1 += std::max(0.6 * f, 2e-5) / dn;
        f = dented_field(g, rel + t1 * d);
        if (f <= 1e-9) {
          inside = true;
          break;
        }
      }
      if (!inside) return false;
      for (int i = 0; i < 30; ++i) {
        const double tm = 0.5 * (t0 + t1);
        (dented_field(g, rel + tm * d) > 0 ? t0 : t1) = tm;
      }
      t1 = 0.5 * (t0 + t1);
    }
    t_in = t1;
    t_out = e1;
    on_face = g.squeeze_m > 0 && dent_weight(g, (rel + t1 * d).normalized()) >= 0.5;
    return t_in < t_out;
  }
  double s0 = -kInf, s1 = kInf;
  if (std::abs(d.x()) > 1e-15) {
    s0 = (-g.clip - rel.x()) / d.x();
    s1 = (g.clip - rel.x()) / d.x();
    if (s0 > s1) std::swap(s0, s1);
  } else if (std::abs(rel.x()) > g.clip) {
    return false;
  }
  on_face = s0 > e0;
  t_in = std::max(e0, s0);
  t_out = std::min(e1, s1);
  return t_in < t_out && t_in > 0;
}

/// Entry of the ray into a box (t > 0) and the axis of the face it enters by.
inline bool box_entry(const Box& box, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double& t_in, int& axis) {
  double lo = 0, hi = kInf;
  axis = -1;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-15) {
      if (o[k] < box.lo[k] || o[k] > box.hi[k]) return false;
      continue;
    }
    double a = (box.lo[k] - o[k]) / d[k], b = (box.hi[k] - o[k]) / d[k];
    if (a > b) std::swap(a, b);
    if (a > lo) {
      lo = a;
      axis = k;
    }
    hi = std::min(hi, b);
    if (lo > hi) return false;
  }
  t_in = lo;
  return axis >= 0;  // −1: the camera is inside the box
}

struct Hit {
  double t = kInf;
  std::uint8_t label = StereoTruthView::background;
  Eigen::Vector3d normal;  // unit, G frame
};

/// The nearest surface along o + t·d; `test_*` skip objects whose projected
/// boxes do not contain the pixel (they cannot be hit there).
inline Hit cast(const HeldGeometry& g, const Eigen::Vector3d& o, const Eigen::Vector3d& d, bool test_fruit,
                bool test_finger0, bool test_finger1) {
  Hit hit;
  double f_in = 0, f_out = 0;
  bool on_face = false;
  if (test_fruit && fruit_interval(g, o, d, f_in, f_out, on_face)) {
    hit.t = f_in;
    if (g.cos_dent <= 1) {
      // The dented surface's normal: the field's gradient, by central differences.
      hit.label = on_face ? StereoTruthView::contact_face : StereoTruthView::skin;
      const Eigen::Vector3d rel = o + f_in * d - g.centre;
      constexpr double h = 1e-5;
      Eigen::Vector3d grad;
      for (int k = 0; k < 3; ++k) {
        Eigen::Vector3d step = Eigen::Vector3d::Zero();
        step[k] = h;
        grad[k] = dented_field(g, rel + step) - dented_field(g, rel - step);
      }
      hit.normal = grad.normalized();
    } else if (on_face) {
      hit.label = StereoTruthView::contact_face;
      hit.normal = Eigen::Vector3d(d.x() < 0 ? 1.0 : -1.0, 0, 0);
    } else {
      hit.label = StereoTruthView::skin;
      const Eigen::Vector3d rel = o + f_in * d - g.centre;
      hit.normal = rel.cwiseProduct(g.inv_semi).cwiseProduct(g.inv_semi).normalized();
    }
  }
  if (!g.fingers_visible) return hit;
  // A finger is the box minus the fruit: where the ray enters its box before it
  // reaches the fruit, it sees the finger; where the box begins inside the fruit,
  // the fruit's surface is nearer anyway.
  for (int side = 0; side < 2; ++side) {
    if (!(side == 0 ? test_finger0 : test_finger1)) continue;
    double b_in = 0;
    int axis = 0;
    if (box_entry(g.fingers[side], o, d, b_in, axis) && b_in < hit.t) {
      hit.t = b_in;
      hit.label = StereoTruthView::finger;
      hit.normal = Eigen::Vector3d::Zero();
      hit.normal[axis] = d[axis] < 0 ? 1.0 : -1.0;
    }
  }
  return hit;
}

Eigen::Isometry3d camera_pose(const StereoRigSpec& s, StereoSide side) {
  // The rig frame before the yaw: x = −G x, y = G z (image down towards the
  // fingertips), z = G y; then swung about G's z through the grasp point.
  Eigen::Isometry3d T_unswung = Eigen::Isometry3d::Identity();
  T_unswung.linear() << -1, 0, 0, 0, 0, 1, 0, 1, 0;
  T_unswung.translation() = Eigen::Vector3d(0, -s.standoff_m, 0);
  const Eigen::Isometry3d T_gripper_rig = Eigen::Translation3d(0, 0, s.grasp_point_m) *
                                          Eigen::AngleAxisd(s.view_yaw_deg * M_PI / 180, Eigen::Vector3d::UnitZ()) *
                                          T_unswung;
  const double sign = side == StereoSide::left ? 1.0 : -1.0;
  // The left camera sits at rig x = −B/2 and turns (about its y) towards +x.
  const Eigen::Isometry3d T_rig_camera = Eigen::Translation3d(-sign * s.baseline_m / 2, 0, 0) *
                                         Eigen::AngleAxisd(sign * s.toe_in_deg * M_PI / 180, Eigen::Vector3d::UnitY());
  return T_gripper_rig * T_rig_camera;
}

cv::Rect image_rect(const StereoRigSpec& s) { return {0, 0, s.width_px, s.height_px}; }

/// Pixels where a box can be seen: a grid over it projected, with a margin for
/// the distortion bending edges between the grid points; the whole image when a
/// part of the box is behind the camera.
cv::Rect projected_rect(const PinholeCamera& camera, const Eigen::Isometry3d& T_camera_gripper,
                        const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, const cv::Rect& image) {
  constexpr int kSteps = 4;
  double u0 = kInf, v0 = kInf, u1 = -kInf, v1 = -kInf;
  for (int i = 0; i <= kSteps; ++i)
    for (int j = 0; j <= kSteps; ++j)
      for (int k = 0; k <= kSteps; ++k) {
        const Eigen::Vector3d w(static_cast<double>(i) / kSteps, static_cast<double>(j) / kSteps,
                                static_cast<double>(k) / kSteps);
        const Eigen::Vector3d p = T_camera_gripper * (lo + (hi - lo).cwiseProduct(w));
        if (p.z() < 1e-3) return image;
        const Eigen::Vector2d px = camera.project(p);
        u0 = std::min(u0, px.x());
        v0 = std::min(v0, px.y());
        u1 = std::max(u1, px.x());
        v1 = std::max(v1, px.y());
      }
  constexpr double kMarginPx = 3;
  const double big = 1e6;  // clamps before the int conversion
  const int x0 = static_cast<int>(std::floor(std::clamp(u0 - kMarginPx, -big, big)));
  const int y0 = static_cast<int>(std::floor(std::clamp(v0 - kMarginPx, -big, big)));
  const int x1 = static_cast<int>(std::ceil(std::clamp(u1 + kMarginPx, -big, big)));
  const int y1 = static_cast<int>(std::ceil(std::clamp(v1 + kMarginPx, -big, big)));
  return cv::Rect(cv::Point(x0, y0), cv::Point(x1 + 1, y1 + 1)) & image;
}

/// The projected rects of the fruit and the two fingers in one camera.
struct ObjectRects {
  cv::Rect fruit, finger[2];
  cv::Rect all() const { return fruit | finger[0] | finger[1]; }
};

ObjectRects object_rects(const StereoRigSpec& spec, const CameraIntrinsics& intrinsics,
                         const Eigen::Isometry3d& T_gripper_camera, const HeldGeometry& g) {
  const PinholeCamera camera(intrinsics);
  const Eigen::Isometry3d T_camera_gripper = T_gripper_camera.inverse();
  const cv::Rect image = image_rect(spec);
  ObjectRects r;
  r.fruit = projected_rect(camera, T_camera_gripper, g.centre - g.semi, g.centre + g.semi, image);
  for (int side = 0; side < 2; ++side)
    r.finger[side] = g.fingers_visible ? projected_rect(camera, T_camera_gripper, g.fingers[side].lo,
                                                        g.fingers[side].hi, image)
                                       : cv::Rect();
  return r;
}

void check_camera_outside(const StereoRigSpec& spec, const HeldGeometry& g, const Eigen::Vector3d& origin) {
  const double inside = (origin - g.centre).cwiseProduct(g.inv_semi).norm();
  require(inside > 1.05, "camera distance from the fruit centre (× its semi-axes)", inside,
          "> 1.05: the fruit must sit in front of the cameras (standoff_m, centre_offset_m)");
  if (!g.fingers_visible) return;
  for (const Box& b : g.fingers) {
    const bool in_box = (origin.array() >= b.lo.array()).all() && (origin.array() <= b.hi.array()).all();
    require(!in_box, "camera inside a finger, standoff_m", spec.standoff_m, "larger");
  }
}

}  // namespace

// ---- squeeze ---------------------------------------------------------------------

double fruit_stiffness_kpa_per_mm(const SoftGripper& gripper, double diameter_m, const FruitSqueezeModel& model) {
  validate(model);
  require(std::isfinite(diameter_m) && diameter_m > 0, "diameter_m", diameter_m, "finite and > 0");
  const double p_contact = gripper.contact_pressure_kpa(diameter_m);
  const double p_damage = gripper.damage_pressure_kpa(diameter_m);
  if (!std::isfinite(p_contact) || p_damage <= p_contact) return kInf;
  return (p_damage - p_contact) / model.damage_squeeze_mm;
}

double squeeze_mm_at_pressure(const SoftGripper& gripper, double diameter_m, double pressure_kpa,
                              const FruitSqueezeModel& model) {
  require(std::isfinite(pressure_kpa), "pressure_kpa", pressure_kpa, "finite");
  const double stiffness = fruit_stiffness_kpa_per_mm(gripper, diameter_m, model);
  const double p_contact = gripper.contact_pressure_kpa(diameter_m);
  if (!(pressure_kpa > p_contact)) return 0;  // also: the fingertips never reach it
  const double cap_mm = model.max_squeeze_fraction * diameter_m * 500;
  if (std::isinf(stiffness)) return cap_mm;  // damaged at the touch: it gives all the way
  return std::min(cap_mm, (pressure_kpa - p_contact) / stiffness);
}

StereoRigSpec StereoRigSpec::qvga() {
  StereoRigSpec s;
  s.width_px = 320;
  s.height_px = 240;
  s.focal_px = 280;
  return s;
}

StereoRigSpec StereoRigSpec::on_cell() {
  StereoRigSpec s;
  s.view_yaw_deg = 40;
  s.fingers.width_m = 0.014;
  s.fingers.wrap_m = 0.002;
  s.fingers.dent_half_angle_deg = 55;
  return s;
}

// ---- skin ------------------------------------------------------------------------

/// The fruit's skin: brightness factors (mean ≈ 1) on the six faces of a cube map
/// over the ellipsoid's normalized directions.
struct StereoRigRenderer::Skin {
  std::uint32_t seed = 0;
  std::array<cv::Mat, 6> faces;  // CV_32F, kSkinTexels²: +x −x +y −y +z −z

  float sample(const Eigen::Vector3d& m) const {
    const double ax = std::abs(m.x()), ay = std::abs(m.y()), az = std::abs(m.z());
    int face;
    double s, t;
    if (ax >= ay && ax >= az) {
      face = m.x() > 0 ? 0 : 1;
      s = m.y() / ax;
      t = m.z() / ax;
    } else if (ay >= az) {
      face = m.y() > 0 ? 2 : 3;
      s = m.x() / ay;
      t = m.z() / ay;
    } else {
      face = m.z() > 0 ? 4 : 5;
      s = m.x() / az;
      t = m.y() / az;
    }
    // Bilinear: the two cameras sample the skin at different sub-texel places, and
    // it must look the same to both.
    constexpr double kScale = 0.5 * (kSkinTexels - 1);
    const double x = (s + 1) * kScale, y = (t + 1) * kScale;
    const int x0 = std::clamp(static_cast<int>(x), 0, kSkinTexels - 2);
    const int y0 = std::clamp(static_cast<int>(y), 0, kSkinTexels - 2);
    const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
    const cv::Mat& img = faces[face];
    const float* r0 = img.ptr<float>(y0) + x0;
    const float* r1 = img.ptr<float>(y0 + 1) + x0;
    const float top = r0[0] + fx * (r0[1] - r0[0]);
    const float bottom = r1[0] + fx * (r1[1] - r1[0]);
    return top + fy * (bottom - top);
  }
};

namespace {

/// Small round spots (pores dark, lenticels light), antialiased, as a 0–1 mask.
cv::Mat spots(cv::RNG& rng, int count, double min_radius, double max_radius) {
  constexpr int kShift = 4;  // sub-texel centres and radii
  cv::Mat mask(kSkinTexels, kSkinTexels, CV_8U, cv::Scalar(0));
  for (int i = 0; i < count; ++i) {
    const cv::Point c(static_cast<int>(rng.uniform(0.0, static_cast<double>(kSkinTexels)) * (1 << kShift)),
                      static_cast<int>(rng.uniform(0.0, static_cast<double>(kSkinTexels)) * (1 << kShift)));
    const int radius = static_cast<int>(rng.uniform(min_radius, max_radius) * (1 << kShift));
    cv::circle(mask, c, radius, cv::Scalar(255), cv::FILLED, cv::LINE_AA, kShift);
  }
  cv::Mat out;
  mask.convertTo(out, CV_32F, 1.0 / 255);
  cv::GaussianBlur(out, out, cv::Size(0, 0), 0.8);
  return out;
}

}  // namespace

std::shared_ptr<const StereoRigRenderer::Skin> StereoRigRenderer::make_skin(std::uint32_t seed) {
  Skin skin;
  cv::RNG rng(0x5151'0000'0000'0000ULL ^ (static_cast<std::uint64_t>(seed) << 1 | 1));
  skin.seed = seed;
  for (auto& face : skin.faces) {
    cv::Mat lum(kSkinTexels, kSkinTexels, CV_32F, cv::Scalar(1.0f));
    // Low-frequency mottle (a few blotches across a face, ±6 %).
    cv::Mat low(6, 6, CV_32F), mottle;
    rng.fill(low, cv::RNG::NORMAL, 0.0, 1.0);
    cv::resize(low, mottle, lum.size(), 0, 0, cv::INTER_CUBIC);
    lum += 0.06 * mottle;
    // Fine speckle: what block matching locks on (features of ~1.5 mm, ±12 %).
    cv::Mat speckle(lum.size(), CV_32F);
    rng.fill(speckle, cv::RNG::NORMAL, 0.0, 1.0);
    cv::GaussianBlur(speckle, speckle, cv::Size(0, 0), 2.5);
    cv::Scalar mean, stddev;
    cv::meanStdDev(speckle, mean, stddev);
    lum += (0.12 / std::max(stddev[0], 1e-6)) * (speckle - mean[0]);
    // Pores / dimples (darker) and lenticels (lighter), 1–2 mm across.
    lum -= 0.30 * spots(rng, 260, 2.0, 3.8);
    lum += 0.16 * spots(rng, 70, 2.2, 4.0);
    // The lens's blur: nothing on the skin is finer than a pixel at the default
    // standoff, or each camera would sample it at its own phase and see another skin.
    cv::GaussianBlur(lum, lum, cv::Size(0, 0), 1.0);
    cv::max(lum, 0.45, lum);
    cv::min(lum, 1.30, lum);
    face = lum;
  }
  return std::make_shared<const Skin>(std::move(skin));
}

std::shared_ptr<const StereoRigRenderer::Skin> StereoRigRenderer::skin(std::uint32_t seed) const {
  std::lock_guard lock(skin_mutex_);
  // One fruit is held for many frames: its skin is made once, at the first.
  if (!skin_ || skin_->seed != seed) skin_ = make_skin(seed);
  return skin_;
}

// ---- renderer --------------------------------------------------------------------

StereoRigRenderer::StereoRigRenderer(StereoRigSpec spec) : spec_(std::move(spec)) {
  validate(spec_);
  const int w = spec_.width_px, h = spec_.height_px;
  for (int i = 0; i < 2; ++i) {
    const StereoSide side = i == 0 ? StereoSide::left : StereoSide::right;
    Camera& cam = cameras_[i];
    cam.intrinsics.camera_name = i == 0 ? "stereo_left" : "stereo_right";
    cam.intrinsics.image_width_px = w;
    cam.intrinsics.image_height_px = h;
    cam.intrinsics.fx_px = cam.intrinsics.fy_px = spec_.focal_px;
    cam.intrinsics.cx_px = spec_.cx_used_px();
    cam.intrinsics.cy_px = spec_.cy_used_px();
    cam.intrinsics.distortion = spec_.distortion;
    cam.T_gripper_camera = camera_pose(spec_, side);
    const PinholeCamera camera(cam.intrinsics);  // validates the intrinsics
    const Eigen::Matrix3f R = cam.T_gripper_camera.linear().cast<float>();
    cam.rays.resize(static_cast<std::size_t>(w) * h * 3);
    for (int v = 0; v < h; ++v)
      for (int u = 0; u < w; ++u) {
        Eigen::Vector2d n;
        try {
          n = camera.undistort_to_normalized({u, v});
        } catch (const GeometryError& e) {
          throw InputError(fmt::format("stereo rig: the distortion [{}] cannot be inverted at pixel ({}, {}): {}",
                                       fmt::join(spec_.distortion, ", "), u, v, e.what()));
        }
        const Eigen::Vector3f d = R * Eigen::Vector3f(static_cast<float>(n.x()), static_cast<float>(n.y()), 1.0f);
        float* out = &cam.rays[(static_cast<std::size_t>(v) * w + u) * 3];
        out[0] = d.x();
        out[1] = d.y();
        out[2] = d.z();
      }
  }
  if (spec_.noise_sigma > 0) {
    // Kept as its positive and negative parts (converting to bytes saturates the
    // other part to 0), so a frame adds one and subtracts the other with
    // saturating byte arithmetic: the same as clamping pixel + noise.
    cv::Mat noise(1, w * h * 3 + static_cast<int>(kNoiseSlack), CV_32F);
    cv::RNG rng(0x57e4'e000'0000'0000ULL ^ spec_.noise_seed);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, spec_.noise_sigma);
    noise.convertTo(noise_pos_, CV_8U);
    noise.convertTo(noise_neg_, CV_8U, -1.0);
  }
}

StereoRigRenderer::~StereoRigRenderer() = default;

void StereoRigRenderer::render(const HeldFruitState& fruit, cv::Mat& left, cv::Mat& right) const {
  const HeldGeometry g = held_geometry(spec_, fruit);
  for (const Camera& cam : cameras_) check_camera_outside(spec_, g, cam.T_gripper_camera.translation());
  const auto s = skin(fruit.texture_seed);
  render_one(fruit, *s, cameras_[0], 0, left);
  render_one(fruit, *s, cameras_[1], 1, right);
}

void StereoRigRenderer::render_one(const HeldFruitState& fruit, const Skin& skin, const Camera& cam,
                                   std::uint64_t noise_stream, cv::Mat& out) const {
  const int w = spec_.width_px, h = spec_.height_px;
  if (out.rows != h || out.cols != w || out.type() != CV_8UC3 || !out.isContinuous()) out.create(h, w, CV_8UC3);
  const auto& bg = spec_.background_bgr;
  out.setTo(cv::Scalar(bg[0], bg[1], bg[2]));

  const HeldGeometry g = held_geometry(spec_, fruit);
  const ObjectRects rects = object_rects(spec_, cam.intrinsics, cam.T_gripper_camera, g);
  const cv::Rect all = rects.all();
  const Eigen::Vector3d o = cam.T_gripper_camera.translation();
  const double ambient = spec_.ambient, direct = 1.0 - spec_.ambient;
  const Eigen::Vector3d& fruit_bgr = fruit.colour_bgr;
  const Eigen::Vector3d& finger_bgr = spec_.fingers.colour_bgr;
  for (int v = all.y; v < all.y + all.height; ++v) {
    auto* row = out.ptr<cv::Vec3b>(v);
    for (int u = all.x; u < all.x + all.width; ++u) {
      const cv::Point px(u, v);
      const bool in_fruit = rects.fruit.contains(px), in_f0 = rects.finger[0].contains(px),
                 in_f1 = rects.finger[1].contains(px);
      if (!in_fruit && !in_f0 && !in_f1) continue;
      const float* r = &cam.rays[(static_cast<std::size_t>(v) * w + u) * 3];
      const Eigen::Vector3d d(r[0], r[1], r[2]);
      const Hit hit = cast(g, o, d, in_fruit, in_f0, in_f1);
      if (hit.label == StereoTruthView::background) continue;
      const double light = ambient + direct * std::max(0.0, hit.normal.dot(g.to_light));
      if (hit.label == StereoTruthView::finger) {
        row[u] = cv::Vec3b(sat(finger_bgr[0] * light), sat(finger_bgr[1] * light), sat(finger_bgr[2] * light));
        continue;
      }
      // The skin belongs to the material point: its direction on the free ellipsoid.
      const Eigen::Vector3d m = (o + hit.t * d - g.centre).cwiseProduct(g.inv_semi);
      const double k = light * skin.sample(m);
      row[u] = cv::Vec3b(sat(fruit_bgr[0] * k), sat(fruit_bgr[1] * k), sat(fruit_bgr[2] * k));
    }
  }

  if (noise_pos_.empty()) return;
  std::seed_seq seq{spec_.noise_seed, static_cast<std::uint32_t>(fruit.frame_index),
                    static_cast<std::uint32_t>(fruit.frame_index >> 32), static_cast<std::uint32_t>(noise_stream)};
  std::mt19937 rng(seq);
  const std::size_t offset = rng() % kNoiseSlack;
  // Windows of the tables (only read, though cv::Mat's data pointer is mutable).
  const cv::Mat pos(h, w, CV_8UC3, noise_pos_.data + offset), neg(h, w, CV_8UC3, noise_neg_.data + offset);
  cv::add(out, pos, out);
  cv::subtract(out, neg, out);
}

// ---- truth -----------------------------------------------------------------------

StereoTruthView StereoRigTruth::view(const HeldFruitState& fruit, StereoSide side) const {
  const StereoRigSpec& spec = renderer_.spec_;
  const auto& cam = renderer_.cameras_[side == StereoSide::left ? 0 : 1];
  const HeldGeometry g = held_geometry(spec, fruit);
  check_camera_outside(spec, g, cam.T_gripper_camera.translation());
  const int w = spec.width_px, h = spec.height_px;
  StereoTruthView t;
  t.label = cv::Mat(h, w, CV_8U, cv::Scalar(StereoTruthView::background));
  const float nan = std::numeric_limits<float>::quiet_NaN();
  t.depth_m = cv::Mat(h, w, CV_32F, cv::Scalar(nan));
  t.point_gripper_m = cv::Mat(h, w, CV_32FC3, cv::Scalar(nan, nan, nan));
  const Eigen::Vector3d o = cam.T_gripper_camera.translation();
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const float* r = &cam.rays[(static_cast<std::size_t>(v) * w + u) * 3];
      const Eigen::Vector3d d(r[0], r[1], r[2]);
      const Hit hit = cast(g, o, d, true, true, true);
      if (hit.label == StereoTruthView::background) continue;
      const Eigen::Vector3d p = o + hit.t * d;
      t.label.at<std::uint8_t>(v, u) = hit.label;
      t.depth_m.at<float>(v, u) = static_cast<float>(hit.t);  // the rays have unit camera z
      t.point_gripper_m.at<cv::Vec3f>(v, u) =
          cv::Vec3f(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
    }
  return t;
}

ContactTruth StereoRigTruth::contacts(const HeldFruitState& fruit) const {
  const HeldGeometry g = held_geometry(renderer_.spec_, fruit);
  ContactTruth c;
  c.indentation_mm = fruit.squeeze_mm;
  c.width_m = 2 * g.clip;
  c.free_width_m = 2 * g.semi.x();
  if (g.cos_dent <= 1) {
    // The dent's core, where it is deeper than half the squeeze (w² ≥ ½).
    const double cos_core = g.cos_dent + std::sqrt(0.5) * (1 - g.cos_dent);
    const double sin_core = std::sqrt(std::max(0.0, 1 - cos_core * cos_core));
    c.contact_radius_y_m = fruit.squeeze_mm > 0 ? g.semi.y() * sin_core : 0;
    c.contact_radius_z_m = fruit.squeeze_mm > 0 ? g.semi.z() * sin_core : 0;
  } else {
    const double k = g.clip / g.semi.x();
    c.contact_radius_y_m = g.semi.y() * std::sqrt(std::max(0.0, 1 - k * k));
    c.contact_radius_z_m = g.semi.z() * std::sqrt(std::max(0.0, 1 - k * k));
  }
  c.centre_gripper_m[0] = g.centre + Eigen::Vector3d(g.clip, 0, 0);
  c.centre_gripper_m[1] = g.centre - Eigen::Vector3d(g.clip, 0, 0);
  return c;
}

Eigen::Isometry3d StereoRigTruth::T_gripper_camera(StereoSide side) const {
  return renderer_.cameras_[side == StereoSide::left ? 0 : 1].T_gripper_camera;
}

Eigen::Isometry3d StereoRigTruth::T_left_right() const {
  return T_gripper_camera(StereoSide::left).inverse() * T_gripper_camera(StereoSide::right);
}

const CameraIntrinsics& StereoRigTruth::intrinsics(StereoSide side) const {
  return renderer_.cameras_[side == StereoSide::left ? 0 : 1].intrinsics;
}

}  // namespace softpick::sim
