#include "softpick/sim/scene.hpp"

#include <fmt/format.h>

#include <cmath>

#include "softpick/config/yaml_reader.hpp"
#include "softpick/core/errors.hpp"
#include "softpick/core/pose.hpp"

namespace softpick::sim {
namespace {

ColourBgr read_colour(const YamlMap& m, const std::string& key, const ColourBgr& fallback, bool required) {
  if (!required && !m.has(key)) {
    m.mark_read(key);
    return fallback;
  }
  const auto c = m.fixed_numbers<3>(key);
  for (double v : c)
    if (v < 0 || v > 255) m.fail(key, fmt::format("each channel must be in [0, 255], got [{}, {}, {}]", c[0], c[1], c[2]));
  return {c[0], c[1], c[2]};
}

/// A pose given as {translation_m: [x,y,z], rotation_vector_rad: [rx,ry,rz]}.
Eigen::Isometry3d read_pose(const YamlMap& parent, const std::string& key) {
  const YamlMap m = parent.map(key);
  const auto t = m.fixed_numbers<3>("translation_m");
  const auto r = m.fixed_numbers<3>("rotation_vector_rad");
  const Eigen::Vector3d rv(r[0], r[1], r[2]);
  if (rv.norm() > M_PI + 1e-9)
    m.fail("rotation_vector_rad", fmt::format("rotation angle must be ≤ π rad, got {} rad", rv.norm()));
  m.finish();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = matrix_from_rotation_vector(rv);
  T.translation() = Eigen::Vector3d(t[0], t[1], t[2]);
  return T;
}

BeltSpec read_belt(const YamlMap& m) {
  BeltSpec b;
  b.height_m = m.number_or("height_m", 0.0, -1.0, 2.0);
  const auto c = m.fixed_numbers_or<2>("centre_xy_m", {b.centre_xy_m.x(), b.centre_xy_m.y()});
  b.centre_xy_m = {c[0], c[1]};
  const auto d = m.fixed_numbers<2>("direction");
  const Eigen::Vector2d dir(d[0], d[1]);
  if (std::fabs(dir.norm() - 1.0) > 1e-3)
    m.fail("direction", fmt::format("must be a unit vector in base xy, got [{}, {}] (length {})", d[0], d[1], dir.norm()));
  b.direction = dir.normalized();
  b.speed_m_s = m.number("speed_m_s", 0.0, 2.0);
  b.width_m = m.number("width_m", 0.05, 3.0);
  b.start_m = m.number("start_m", -10, 10);
  b.end_m = m.number("end_m", -10, 10);
  if (b.end_m <= b.start_m + 0.1)
    m.fail("end_m", fmt::format("must exceed start_m ({} m) by at least 0.1 m, got {} m", b.start_m, b.end_m));
  if (m.has("encoder_counts_per_m")) b.encoder_counts_per_m = m.number("encoder_counts_per_m", 1.0, 1e7);
  else m.mark_read("encoder_counts_per_m");
  b.colour_bgr = read_colour(m, "colour_bgr", b.colour_bgr, false);
  m.finish();
  return b;
}

FruitPopulationSpec read_fruit(const YamlMap& m, bool is_static) {
  FruitPopulationSpec f;
  if (is_static) {
    if (m.has("spawn_interval_s"))
      m.fail("spawn_interval_s", "only for a moving belt (belt.speed_m_s > 0); a static table takes 'count'");
    if (m.has("spawn_jitter"))
      m.fail("spawn_jitter", "only for a moving belt (belt.speed_m_s > 0)");
    f.count = m.integer("count", 0, 200);
  } else {
    if (m.has("count"))
      m.fail("count", "only for a static table (belt.speed_m_s = 0); a moving belt takes 'spawn_interval_s'");
    f.spawn_interval_s = m.number("spawn_interval_s", 0.05, 600);
    f.spawn_jitter = m.number_or("spawn_jitter", f.spawn_jitter, 0.0, 0.9);
  }
  f.squash_max = m.number_or("squash_max", f.squash_max, 0.0, 0.3);
  f.lateral_spread_m = m.number_or("lateral_spread_m", f.lateral_spread_m, 0.0, 1.5);
  f.touching_probability = m.number_or("touching_probability", f.touching_probability, 0.0, 1.0);
  const YamlMap types = m.map("types");
  for (const auto& name : known_fruit_types()) {
    if (!types.has(name)) {
      types.mark_read(name);
      continue;
    }
    const YamlMap t = types.map(name);
    FruitTypeSpec spec;
    spec.name = name;
    const auto range = t.fixed_numbers<2>("diameter_range_mm");
    if (range[0] < 10 || range[1] > 200 || range[0] > range[1])
      t.fail("diameter_range_mm", fmt::format("expected [min, max] with 10 ≤ min ≤ max ≤ 200 mm, got [{}, {}]",
                                              range[0], range[1]));
    spec.diameter_min_mm = range[0];
    spec.diameter_max_mm = range[1];
    spec.colour_bgr = read_colour(t, "colour_bgr", ColourBgr::Zero(), true);
    spec.weight = t.number_or("weight", 1.0, 1e-6, 1e6);
    t.finish();
    f.types.push_back(spec);
  }
  types.finish();  // names an unknown fruit type with its line
  if (f.types.empty())
    m.fail("types", fmt::format("needs at least one fruit type (known: {})", fmt::join(known_fruit_types(), ", ")));
  m.finish();
  return f;
}

HardLightSpec read_hard_light(const YamlMap& m) {
  HardLightSpec h;
  h.azimuth_deg = m.number("azimuth_deg", -360.0, 360.0);
  h.elevation_deg = m.number("elevation_deg", 10.0, 90.0);
  h.ambient = m.number_or("ambient", h.ambient, 0.0, 0.9);
  h.azimuth_sweep_deg = m.number_or("azimuth_sweep_deg", h.azimuth_sweep_deg, 0.0, 180.0);
  h.elevation_sweep_deg = m.number_or("elevation_sweep_deg", h.elevation_sweep_deg, 0.0, 80.0);
  // Below 10° the cast shadows run off the belt and the light grazes it.
  if (h.elevation_deg - h.elevation_sweep_deg < 10.0 || h.elevation_deg + h.elevation_sweep_deg > 90.0)
    m.fail("elevation_sweep_deg", fmt::format("elevation_deg ± elevation_sweep_deg must stay within [10, 90] deg, "
                                              "got {} ± {} deg", h.elevation_deg, h.elevation_sweep_deg));
  h.sweep_period_s = m.number_or("sweep_period_s", h.sweep_period_s, 0.1, 1e6);
  m.finish();
  return h;
}

LightingSpec read_lighting(const YamlMap& m) {
  LightingSpec l;
  l.base_gain = m.number_or("base_gain", l.base_gain, 0.05, 4.0);
  l.variation_amplitude = m.number_or("variation_amplitude", l.variation_amplitude, 0.0, 0.9);
  l.variation_period_s = m.number_or("variation_period_s", l.variation_period_s, 0.1, 1e6);
  if (m.has("hard_light")) l.hard_light = read_hard_light(m.map("hard_light"));
  else m.mark_read("hard_light");
  m.finish();
  return l;
}

TrueCameraSpec read_camera(const YamlMap& m) {
  TrueCameraSpec c;
  auto& k = c.intrinsics;
  k.camera_name = m.string_or("name", "sim_eye_in_hand");
  k.image_width_px = m.integer("width_px", 16, 8192);
  k.image_height_px = m.integer("height_px", 16, 8192);
  k.fx_px = m.number("fx_px", 1.0, 1e5);
  k.fy_px = m.number("fy_px", 1.0, 1e5);
  k.cx_px = m.number("cx_px", 0.0, k.image_width_px - 1.0);
  k.cy_px = m.number("cy_px", 0.0, k.image_height_px - 1.0);
  const auto d = m.fixed_numbers<5>("distortion");
  for (int i = 0; i < 5; ++i) {
    if (std::fabs(d[i]) > 2.0)
      m.fail("distortion", fmt::format("element {} (k1 k2 p1 p2 k3 order) must be in [-2, 2], got {}", i, d[i]));
    k.distortion[i] = d[i];
  }
  c.T_flange_camera = read_pose(m, "T_flange_camera");
  c.exposure_s = m.number_or("exposure_s", c.exposure_s, 0.0, 0.1);
  c.noise_sigma = m.number_or("noise_sigma", c.noise_sigma, 0.0, 30.0);
  m.finish();
  try {
    PinholeCamera check(k);
  } catch (const InputError& e) {
    m.fail("fx_px", fmt::format("invalid camera: {}", e.what()));
  }
  return c;
}

CheckerboardSpec read_checkerboard(const YamlMap& m) {
  CheckerboardSpec b;
  b.enabled = m.boolean_or("enabled", false);
  b.cols = m.integer_or("cols", b.cols, 2, 40);
  b.rows = m.integer_or("rows", b.rows, 2, 40);
  b.square_mm = m.number_or("square_mm", b.square_mm, 1.0, 200.0);
  b.margin_mm = m.number_or("margin_mm", b.margin_mm, 0.0, 200.0);
  if (m.has("pose")) b.T_base_board = read_pose(m, "pose");
  else if (b.enabled) m.fail("enabled", "an enabled checkerboard needs a 'pose' (translation_m, rotation_vector_rad)");
  else m.mark_read("pose");
  m.finish();
  return b;
}

BinSpec read_bin(const YamlMap& m) {
  BinSpec b;
  const auto c = m.fixed_numbers_or<3>("centre_m", {b.centre_m.x(), b.centre_m.y(), b.centre_m.z()});
  b.centre_m = {c[0], c[1], c[2]};
  const auto s = m.fixed_numbers_or<2>("size_m", {b.size_m.x(), b.size_m.y()});
  if (s[0] <= 0 || s[1] <= 0) m.fail("size_m", fmt::format("both sides must be > 0 m, got [{}, {}]", s[0], s[1]));
  b.size_m = {s[0], s[1]};
  m.finish();
  return b;
}

}  // namespace

double LightingSpec::gain_at(double t_s) const {
  return base_gain * (1.0 + variation_amplitude * std::sin(2.0 * M_PI * t_s / variation_period_s));
}

Eigen::Vector3d HardLightSpec::direction_at(double t_s) const {
  const double phase = std::sin(2.0 * M_PI * t_s / sweep_period_s);
  const double az = (azimuth_deg + azimuth_sweep_deg * phase) * M_PI / 180.0;
  const double el = (elevation_deg + elevation_sweep_deg * phase) * M_PI / 180.0;
  return {std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};
}

Eigen::Vector3d CheckerboardSpec::corner_base_m(int i, int j) const {
  return T_base_board * Eigen::Vector3d(i * square_mm * 1e-3, j * square_mm * 1e-3, 0.0);
}

const std::vector<std::string>& known_fruit_types() {
  static const std::vector<std::string> names{"apple", "orange", "lemon", "lime", "peach"};
  return names;
}

Scene load_scene(const std::filesystem::path& path) {
  const YamlMap root = YamlMap::load_file(path, YamlFileKind::config);
  Scene s;
  s.file = path;
  s.name = root.string_or("name", path.stem().string());
  s.seed = static_cast<std::uint32_t>(root.integer_or("seed", 1, 0));
  s.belt = read_belt(root.map("belt"));
  s.fruit = read_fruit(root.map("fruit"), s.is_static());
  s.lighting = read_lighting(root.map_or_empty("lighting"));
  {
    const YamlMap d = root.map_or_empty("distractors");
    s.distractors.leaves = d.integer_or("leaves", 0, 0, 1000);
    s.distractors.stains = d.integer_or("stains", 0, 0, 1000);
    d.finish();
  }
  // The true camera: inline (camera:) or shared by several scenes (camera_file:,
  // a YAML file whose top-level camera: map has the same keys).
  if (root.has("camera_file")) {
    if (root.has("camera")) root.fail("camera", "give either camera or camera_file, not both");
    const YamlMap camera_file = YamlMap::load_file(root.path("camera_file"), YamlFileKind::config);
    s.camera = read_camera(camera_file.map("camera"));
    camera_file.finish();
  } else {
    s.camera = read_camera(root.map("camera"));
  }
  s.checkerboard = read_checkerboard(root.map_or_empty("checkerboard"));
  s.bin = read_bin(root.map_or_empty("bin"));
  if (root.has("air_supply")) {
    const YamlMap a = root.map("air_supply");
    s.air_supply.pressure_kpa = a.number("pressure_kpa", 1.0, 1000.0);
    a.finish();
  }
  root.finish();
  return s;
}

}  // namespace softpick::sim
