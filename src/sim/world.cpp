#include "softpick/sim/world.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "softpick/core/errors.hpp"

namespace softpick::sim {
namespace {

/// Largest normalized radius (x/z, y/z) that the image corners reach, so points
/// far outside the field of view are rejected before the distortion polynomial
/// (which folds back beyond its valid range) could map them into the image.
double image_corner_radius(const PinholeCamera& cam) {
  const auto& k = cam.intrinsics();
  double r = 0;
  for (double u : {0.0, k.image_width_px - 1.0})
    for (double v : {0.0, k.image_height_px - 1.0}) r = std::max(r, cam.undistort_to_normalized({u, v}).norm());
  return r;
}

/// Radius of the ellipse with semi-axes (a, b), yawed by yaw, in direction phi.
double radius_towards(double a, double b, double yaw, double phi) {
  const double c = std::cos(phi - yaw), s = std::sin(phi - yaw);
  return 1.0 / std::sqrt(c * c / (a * a) + s * s / (b * b));
}

}  // namespace

Eigen::Matrix3d Fruit::rotation() const { return Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }

World::World(Scene scene, std::optional<std::uint32_t> seed)
    : scene_(std::move(scene)),
      seed_(seed.value_or(scene_.seed)),
      rng_(seed_),
      true_camera_(scene_.camera.intrinsics) {
  max_view_radius_ = 1.05 * image_corner_radius(true_camera_);
  if (scene_.is_static()) {
    populate_static();
  } else {
    // Start with a populated belt, as if it had been running: arrivals from about
    // the instant a fruit arriving then would reach the end now, at a seeded phase
    // within one interval (else, with arrivals sparser than the belt is long, the
    // only fruit would sit exactly at the end).
    const auto& b = scene_.belt;
    std::uniform_real_distribution<double> phase(0.0, 1.0);
    next_arrival_s_ = -(b.end_m - b.start_m) / b.speed_m_s + scene_.fruit.spawn_interval_s * phase(rng_);
    advance_to(0.0);
  }
}

Fruit World::make_fruit(std::uint64_t id, double s_m, double w_m) {
  const auto& spec = scene_.fruit;
  std::vector<double> weights;
  for (const auto& t : spec.types) weights.push_back(t.weight);
  std::discrete_distribution<std::size_t> pick_type(weights.begin(), weights.end());
  const FruitTypeSpec& type = spec.types[pick_type(rng_)];
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Fruit f;
  f.id = id;
  f.type = type.name;
  f.diameter_mm = type.diameter_min_mm + (type.diameter_max_mm - type.diameter_min_mm) * unit(rng_);
  const double a = f.diameter_mm * 0.5e-3;
  const double qb = spec.squash_max * unit(rng_), qc = spec.squash_max * unit(rng_);
  f.semi_axes_m = {a, a * (1.0 - qb), a * (1.0 - qc)};
  f.yaw_rad = 2.0 * M_PI * unit(rng_);
  // Natural variation of one fruit's colour around its type's.
  const double shade = 0.9 + 0.2 * unit(rng_);
  f.colour_bgr = (type.colour_bgr * shade).cwiseMin(255.0);
  f.position_m = belt_point(s_m, w_m, f.semi_axes_m.z());
  f.velocity_m_s = Eigen::Vector3d(scene_.belt.direction.x(), scene_.belt.direction.y(), 0.0) * scene_.belt.speed_m_s;
  return f;
}

void World::spawn_arrival(double spawn_time_s) {
  // A feeder drops fruit onto free belt: a few lateral positions are tried and an
  // arrival that would overlap fruit already there is skipped (the next one comes
  // one interval later), so fruit never interpenetrate even on a crowded belt.
  for (int attempt = 0; attempt < 8; ++attempt) {
    std::vector<Fruit> arrivals = draw_arrival(spawn_time_s);
    bool free = true;
    for (const auto& a : arrivals)
      for (const auto& f : fruits_) {
        const Eigen::Vector3d then = f.position_m - f.velocity_m_s * (time_s_ - spawn_time_s);
        free = free && (then - a.position_m).head<2>().norm() >= f.semi_axes_m.x() + a.semi_axes_m.x();
      }
    if (!free) continue;
    for (auto& f : arrivals) {
      f.position_m += f.velocity_m_s * (time_s_ - spawn_time_s);  // it has ridden the belt since
      fruits_.push_back(f);
    }
    next_id_ += arrivals.size();
    return;
  }
}

std::vector<Fruit> World::draw_arrival(double spawn_time_s) {
  const auto& spec = scene_.fruit;
  const auto& b = scene_.belt;
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double w = spec.lateral_spread_m * (2.0 * unit(rng_) - 1.0);
  const bool pair = unit(rng_) < spec.touching_probability;
  const double half_width = 0.5 * b.width_m;
  auto clamp_w = [&](double w_m, const Fruit& f) {
    const double lim = std::max(0.0, half_width - f.semi_axes_m.x());
    return std::clamp(w_m, -lim, lim);
  };
  // Ids are taken only when the arrival is kept, so they stay consecutive.
  std::uint64_t id = next_id_;
  Fruit first = make_fruit(id, b.start_m, w);
  first.spawn_time_s = spawn_time_s;
  first.position_m = belt_point(b.start_m, clamp_w(w, first), first.semi_axes_m.z());
  std::vector<Fruit> arrivals{first};
  if (pair) {
    Fruit second = make_fruit(id + 1, b.start_m, w);
    second.spawn_time_s = spawn_time_s;
    // Touching: centres apart by the sum of both radii along the line joining them,
    // the second one upstream.
    const double phi_belt = M_PI * (0.5 + unit(rng_));
    const double yaw_belt = std::atan2(b.direction.y(), b.direction.x());
    const double phi = yaw_belt + phi_belt;
    const double d = radius_towards(first.semi_axes_m.x(), first.semi_axes_m.y(), first.yaw_rad, phi) +
                     radius_towards(second.semi_axes_m.x(), second.semi_axes_m.y(), second.yaw_rad, phi + M_PI);
    const double ds = d * std::cos(phi_belt), dw = d * std::sin(phi_belt);
    const double w1 = belt_coordinates_w(first.position_m);
    double w2 = w1 + dw;
    if (std::fabs(w2) > half_width - second.semi_axes_m.x()) w2 = w1 - dw;  // mirror back onto the belt
    second.position_m = belt_point(b.start_m + ds, w2, second.semi_axes_m.z());
    second.touching_id = first.id;
    arrivals[0].touching_id = second.id;
    arrivals.push_back(second);
  }
  return arrivals;
}

double World::belt_coordinates_w(const Eigen::Vector3d& p) const {
  return scene_.belt.across().dot(p.head<2>() - scene_.belt.centre_xy_m);
}

void World::populate_static() {
  const auto& spec = scene_.fruit;
  const auto& b = scene_.belt;
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  int placed = 0;
  for (int attempt = 0; placed < spec.count; ++attempt) {
    if (attempt > 200 * (spec.count + 1))
      throw InputError(fmt::format("{}: cannot place {} fruit without overlap on a {:.2f} m × {:.2f} m table "
                                   "(placed {}); lower fruit.count or widen fruit.lateral_spread_m",
                                   scene_.file.string(), spec.count, b.end_m - b.start_m,
                                   2 * spec.lateral_spread_m, placed));
    const double s = b.start_m + (b.end_m - b.start_m) * unit(rng_);
    const double w = spec.lateral_spread_m * (2.0 * unit(rng_) - 1.0);
    Fruit f = make_fruit(next_id_, s, w);
    const double r = f.semi_axes_m.x();
    bool ok = s - r >= b.start_m && s + r <= b.end_m && std::fabs(w) + r <= 0.5 * b.width_m;
    for (const auto& g : fruits_)
      ok = ok && (g.position_m - f.position_m).head<2>().norm() >= r + g.semi_axes_m.x() + 0.005;
    if (!ok) continue;
    ++next_id_;
    ++placed;
    fruits_.push_back(f);
  }
}

void World::advance_to(double t_s) {
  if (!std::isfinite(t_s) || t_s < time_s_)
    throw InputError(fmt::format("World::advance_to: time must be finite and ≥ the current time {} s, got {} s",
                                 time_s_, t_s));
  const double dt = t_s - time_s_;
  for (auto& f : fruits_) f.position_m += f.velocity_m_s * dt;
  time_s_ = t_s;
  const auto& b = scene_.belt;
  if (!scene_.is_static()) {
    while (next_arrival_s_ <= t_s) {
      spawn_arrival(next_arrival_s_);
      std::uniform_real_distribution<double> jitter(-scene_.fruit.spawn_jitter, scene_.fruit.spawn_jitter);
      next_arrival_s_ += scene_.fruit.spawn_interval_s * (1.0 + jitter(rng_));
    }
  }
  // Fruit carried past the end leave the belt at the instant their centre crossed it.
  struct Leaving {
    double time_s;
    std::uint64_t id;
  };
  std::vector<Leaving> leaving;
  for (const auto& f : fruits_) {
    const double v_along = b.direction.dot(f.velocity_m_s.head<2>());
    const double over = belt_s(f.position_m) - b.end_m;
    if (v_along > 0 && over > 0) leaving.push_back({t_s - over / v_along, f.id});
  }
  std::sort(leaving.begin(), leaving.end(),
            [](const Leaving& x, const Leaving& y) { return x.time_s != y.time_s ? x.time_s < y.time_s : x.id < y.id; });
  for (const auto& l : leaving) {
    const auto it = std::find_if(fruits_.begin(), fruits_.end(), [&](const Fruit& f) { return f.id == l.id; });
    record_removal(static_cast<std::size_t>(it - fruits_.begin()), kLeftBelt, l.time_s);
  }
}

void World::record_removal(std::size_t index, const std::string& reason, double time_s) {
  RemovedFruit r;
  r.fruit = fruits_[index];
  r.fruit.position_m -= r.fruit.velocity_m_s * (time_s_ - time_s);
  r.reason = reason;
  r.time_s = time_s;
  fruits_.erase(fruits_.begin() + static_cast<std::ptrdiff_t>(index));
  removed_.push_back(r);
  if (on_removed_) on_removed_(removed_.back());
}

Fruit* World::find_fruit(std::uint64_t id) noexcept {
  for (auto& f : fruits_)
    if (f.id == id) return &f;
  return nullptr;
}

const Fruit* World::find_fruit(std::uint64_t id) const noexcept {
  for (const auto& f : fruits_)
    if (f.id == id) return &f;
  return nullptr;
}

std::uint64_t World::add_fruit(Fruit fruit) {
  if (fruit.id == 0) fruit.id = next_id_;
  if (find_fruit(fruit.id) != nullptr)
    throw InputError(fmt::format("World::add_fruit: fruit id {} is already in the world", fruit.id));
  for (const auto& r : removed_)
    if (r.fruit.id == fruit.id)
      throw InputError(fmt::format("World::add_fruit: fruit id {} was already used (removed: {})", fruit.id, r.reason));
  if (!fruit.position_m.allFinite() || !fruit.velocity_m_s.allFinite() || !(fruit.semi_axes_m.minCoeff() > 0))
    throw InputError(fmt::format("World::add_fruit: fruit {} needs a finite position and velocity and semi-axes > 0",
                                 fruit.id));
  next_id_ = std::max(next_id_, fruit.id + 1);
  fruits_.push_back(fruit);
  return fruit.id;
}

std::optional<Fruit> World::remove_fruit(std::uint64_t id, const std::string& reason) {
  for (std::size_t i = 0; i < fruits_.size(); ++i) {
    if (fruits_[i].id == id) {
      Fruit f = fruits_[i];
      record_removal(i, reason, time_s_);
      return f;
    }
  }
  return std::nullopt;
}

std::optional<Eigen::Vector3d> World::fruit_position_at(std::uint64_t id, double t_s) const {
  const Fruit* f = find_fruit(id);
  if (f == nullptr) return std::nullopt;
  return Eigen::Vector3d(f->position_m + f->velocity_m_s * (t_s - time_s_));
}

std::vector<FruitInView> World::fruit_in_view(const Eigen::Isometry3d& T_base_flange, double margin_px) const {
  const Eigen::Isometry3d T_camera_base = (T_base_flange * scene_.camera.T_flange_camera).inverse();
  const auto& k = true_camera_.intrinsics();
  std::vector<std::pair<double, FruitInView>> seen;
  for (const auto& f : fruits_) {
    const Eigen::Vector3d p = T_camera_base * f.position_m;
    if (p.z() <= 1e-6 || p.head<2>().norm() / p.z() > max_view_radius_) continue;
    const Eigen::Vector2d px = true_camera_.project(p);
    if (px.x() < margin_px || px.y() < margin_px || px.x() > k.image_width_px - 1 - margin_px ||
        px.y() > k.image_height_px - 1 - margin_px)
      continue;
    seen.push_back({p.norm(), FruitInView{f.id, px, f.position_m}});
  }
  std::sort(seen.begin(), seen.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first < b.first : a.second.id < b.second.id;
  });
  std::vector<FruitInView> out;
  for (const auto& s : seen) out.push_back(s.second);
  return out;
}

std::optional<std::int64_t> World::encoder_count(double t_s) const {
  if (!scene_.belt.encoder_counts_per_m) return std::nullopt;
  return static_cast<std::int64_t>(std::floor(belt_travel_m(t_s) * *scene_.belt.encoder_counts_per_m));
}

Eigen::Vector3d World::belt_point(double s_m, double w_m, double z_above_m) const {
  const auto& b = scene_.belt;
  const Eigen::Vector2d xy = b.centre_xy_m + s_m * b.direction + w_m * b.across();
  return {xy.x(), xy.y(), b.height_m + z_above_m};
}

double World::belt_s(const Eigen::Vector3d& p_base_m) const {
  return scene_.belt.direction.dot(p_base_m.head<2>() - scene_.belt.centre_xy_m);
}

}  // namespace softpick::sim
