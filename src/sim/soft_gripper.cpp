#include "softpick/sim/soft_gripper.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "softpick/core/errors.hpp"

namespace softpick::sim {

namespace {

std::string format_points(const std::vector<MonotoneTable::Point>& pts) {
  std::string s;
  for (const auto& p : pts) s += fmt::format("{}({}, {})", s.empty() ? "" : " ", p.x, p.y);
  return s;
}

void require(bool ok, const char* name, double value, const char* expected) {
  if (!ok) throw InputError(fmt::format("soft gripper: {} = {} must be {}", name, value, expected));
}

}  // namespace

MonotoneTable::MonotoneTable(std::vector<Point> points, std::string what) : points_(std::move(points)) {
  if (points_.size() < 2)
    throw InputError(fmt::format("{}: needs at least two points, got {} [{}]", what, points_.size(),
                                 format_points(points_)));
  for (std::size_t i = 0; i < points_.size(); ++i) {
    const auto& p = points_[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y))
      throw InputError(fmt::format("{}: point {} ({}, {}) is not finite", what, i, p.x, p.y));
    if (i > 0 && !(p.x > points_[i - 1].x))
      throw InputError(fmt::format("{}: x must increase strictly, but point {} has x {} after {} [{}]", what, i, p.x,
                                   points_[i - 1].x, format_points(points_)));
    if (i > 0 && p.y < points_[i - 1].y)
      throw InputError(fmt::format("{}: y must not decrease, but point {} has y {} after {} [{}]", what, i, p.y,
                                   points_[i - 1].y, format_points(points_)));
  }
}

double MonotoneTable::operator()(double x) const {
  if (x <= points_.front().x) return points_.front().y;
  if (x >= points_.back().x) return points_.back().y;
  const auto it = std::upper_bound(points_.begin(), points_.end(), x, [](double v, const Point& p) { return v < p.x; });
  const Point& b = *it;
  const Point& a = *(it - 1);
  return a.y + (b.y - a.y) * (x - a.x) / (b.x - a.x);
}

double MonotoneTable::inverse(double y) const {
  if (y <= points_.front().y) return points_.front().x;
  if (y > points_.back().y) return points_.back().x;
  for (std::size_t i = 1; i < points_.size(); ++i) {
    const Point& a = points_[i - 1];
    const Point& b = points_[i];
    if (y <= b.y) {
      if (b.y == a.y) return a.x;  // flat segment: the first x reaching y
      return a.x + (b.x - a.x) * (y - a.y) / (b.y - a.y);
    }
  }
  return points_.back().x;
}

const char* to_string(GraspOutcome o) noexcept {
  switch (o) {
    case GraspOutcome::captured: return "captured";
    case GraspOutcome::missed: return "missed";
    case GraspOutcome::knocked: return "knocked";
  }
  return "?";
}

const char* to_string(ReleaseCause c) noexcept {
  switch (c) {
    case ReleaseCause::vented: return "vented";
    case ReleaseCause::slipped: return "slipped";
  }
  return "?";
}

SoftGripper::SoftGripper(SoftGripperParams params)
    : params_(std::move(params)),
      closure_(params_.closure_table, "soft gripper closure_table (pressure kPa -> closure mm)"),
      damage_(params_.damage_table, "soft gripper damage_table (diameter mm -> max pressure kPa)") {
  const auto& p = params_;
  require(std::isfinite(p.supply_pressure_kpa) && p.supply_pressure_kpa > 0, "supply_pressure_kpa",
          p.supply_pressure_kpa, "> 0");
  require(std::isfinite(p.inflate_time_s) && p.inflate_time_s > 0, "inflate_time_s", p.inflate_time_s, "> 0");
  require(std::isfinite(p.vent_time_s) && p.vent_time_s > 0, "vent_time_s", p.vent_time_s, "> 0");
  require(p.open_fraction > 0 && p.open_fraction < p.closed_fraction, "open_fraction", p.open_fraction,
          "in (0, closed_fraction)");
  require(p.closed_fraction < 1, "closed_fraction", p.closed_fraction, "in (open_fraction, 1)");
  require(std::isfinite(p.tool_length_m) && p.tool_length_m >= 0, "tool_length_m", p.tool_length_m, ">= 0");
  require(std::isfinite(p.open_radius_mm) && p.open_radius_mm > 0, "open_radius_mm", p.open_radius_mm, "> 0");
  require(std::isfinite(p.capture_radius_m) && p.capture_radius_m > 0, "capture_radius_m", p.capture_radius_m, "> 0");
  require(std::isfinite(p.height_tolerance_m) && p.height_tolerance_m > 0, "height_tolerance_m",
          p.height_tolerance_m, "> 0");
  require(std::isfinite(p.max_hold_accel_m_s2) && p.max_hold_accel_m_s2 > 0, "max_hold_accel_m_s2",
          p.max_hold_accel_m_s2, "> 0");
  require(std::isfinite(p.damage_dwell_s) && p.damage_dwell_s >= 0, "damage_dwell_s", p.damage_dwell_s, ">= 0");
  // From vented, 1 − exp(−T/τ) = closed_fraction after T = inflate_time; from
  // supply, exp(−T/τ) = open_fraction after T = vent_time.
  tau_inflate_s_ = p.inflate_time_s / -std::log(1.0 - p.closed_fraction);
  tau_vent_s_ = p.vent_time_s / -std::log(p.open_fraction);
}

void SoftGripper::command(bool inflate, double robot_time_s) {
  const double t = std::max(robot_time_s, command_time_s_);
  pressure_at_command_kpa_ = pressure_kpa_at(t);
  command_time_s_ = t;
  inflating_ = inflate;
}

double SoftGripper::pressure_kpa_at(double robot_time_s) const {
  const double dt = std::max(0.0, robot_time_s - command_time_s_);
  const double target = inflating_ ? params_.supply_pressure_kpa : 0.0;
  const double tau = inflating_ ? tau_inflate_s_ : tau_vent_s_;
  return target + (pressure_at_command_kpa_ - target) * std::exp(-dt / tau);
}

double SoftGripper::closure_mm_at(double robot_time_s) const { return closure_(pressure_kpa_at(robot_time_s)); }

bool SoftGripper::is_closed_at(double robot_time_s) const {
  // The tiny slack absorbs rounding at exactly inflate_time_s after the command.
  return pressure_kpa_at(robot_time_s) >= params_.closed_fraction * params_.supply_pressure_kpa * (1 - 1e-12);
}

Eigen::Vector3d SoftGripper::grasp_point(const Eigen::Isometry3d& flange) const {
  return flange * Eigen::Vector3d(0, 0, params_.tool_length_m);
}

double SoftGripper::contact_pressure_kpa(double diameter_m) const {
  const double needed_mm = params_.open_radius_mm - diameter_m * 1e3 / 2;
  if (needed_mm <= 0) return 0;
  if (needed_mm > closure_.points().back().y) return std::numeric_limits<double>::infinity();  // never touches
  return closure_.inverse(needed_mm);
}

double SoftGripper::damage_pressure_kpa(double diameter_m) const { return damage_(diameter_m * 1e3); }

GraspEvent SoftGripper::evaluate_grasp(double t_s, const Eigen::Isometry3d& flange,
                                       std::span<const GraspCandidate> fruit, double pressure_kpa) {
  GraspEvent e;
  e.time_s = t_s;
  e.pressure_kpa = pressure_kpa;
  e.grasp_point_m = grasp_point(flange);
  const Eigen::Vector3d axis = flange.linear().col(2);
  const double open_radius_m = params_.open_radius_mm * 1e-3;

  // The nearest fruit to the fingertip point, among those the fingers could reach.
  const GraspCandidate* best = nullptr;
  double best_distance = std::numeric_limits<double>::infinity();
  for (const auto& f : fruit) {
    const double reach = open_radius_m + std::max(f.diameter_m, f.height_m) / 2 + params_.height_tolerance_m;
    const double distance = (f.centre_m - e.grasp_point_m).norm();
    if (distance <= reach && distance < best_distance) {
      best = &f;
      best_distance = distance;
    }
  }
  e.outcome = GraspOutcome::missed;
  if (!best) return e;

  const Eigen::Vector3d d = best->centre_m - e.grasp_point_m;
  e.fruit_id = best->fruit_id;
  e.fruit_centre_m = best->centre_m;
  e.along_m = d.dot(axis);
  e.perp_m = (d - e.along_m * axis).norm();
  const bool fits = best->diameter_m / 2 < open_radius_m;
  const bool on_axis = e.perp_m <= params_.capture_radius_m;
  const bool at_height = std::abs(e.along_m) <= params_.height_tolerance_m;
  const bool overlapping = e.perp_m < open_radius_m + best->diameter_m / 2;
  // Too little pressure for a small fruit: the fingertips close short of it.
  const bool touches = pressure_kpa >= contact_pressure_kpa(best->diameter_m);
  if (on_axis && at_height && fits && touches) {
    e.outcome = GraspOutcome::captured;
  } else if (overlapping && (e.along_m < -params_.height_tolerance_m || (at_height && !on_axis) || !fits)) {
    e.outcome = GraspOutcome::knocked;
  }
  return e;
}

void SoftGripper::note_pressure(HeldFruit& h, double t_s, double pressure_kpa) const {
  if (!(pressure_kpa > damage_pressure_kpa(h.fruit.diameter_m))) {
    h.over_pressure_since_s = std::numeric_limits<double>::quiet_NaN();
    return;
  }
  if (std::isnan(h.over_pressure_since_s)) h.over_pressure_since_s = t_s;
  if (t_s - h.over_pressure_since_s >= params_.damage_dwell_s) h.damaged = true;
}

GripperStepResult SoftGripper::step(double robot_time_s, const Eigen::Isometry3d& flange,
                                    const Eigen::Vector3d& flange_velocity_m_s,
                                    std::span<const GraspCandidate> fruit) {
  GripperStepResult r;
  const double t = robot_time_s;
  const double dt = have_step_ ? t - last_step_s_ : 0.0;
  const double pressure = pressure_kpa_at(t);
  const double supply = params_.supply_pressure_kpa;

  if (held_) {
    held_->centre_m = flange * held_->offset_in_flange_m;
    held_->max_pressure_kpa = std::max(held_->max_pressure_kpa, pressure);
    note_pressure(*held_, t, pressure);
    const double accel = dt > 0 ? (flange_velocity_m_s - last_velocity_m_s_).norm() / dt : 0.0;
    std::optional<ReleaseCause> cause;
    if (pressure < contact_pressure_kpa(held_->fruit.diameter_m)) {
      cause = ReleaseCause::vented;
    } else if (accel > params_.max_hold_accel_m_s2) {
      cause = ReleaseCause::slipped;
    }
    if (cause) {
      r.release = ReleaseEvent{t, held_->fruit.fruit_id, held_->centre_m, *cause, held_->damaged};
      held_.reset();
    }
  }

  if (closed_latched_ && pressure <= params_.open_fraction * supply) closed_latched_ = false;
  if (!closed_latched_ && !held_ && is_closed_at(t)) {
    closed_latched_ = true;
    GraspEvent e = evaluate_grasp(t, flange, fruit, pressure);
    if (e.outcome == GraspOutcome::captured) {
      const auto it = std::find_if(fruit.begin(), fruit.end(),
                                   [&](const GraspCandidate& f) { return f.fruit_id == e.fruit_id; });
      HeldFruit h;
      h.fruit = *it;
      h.offset_in_flange_m = flange.inverse() * it->centre_m;
      h.centre_m = it->centre_m;
      h.max_pressure_kpa = pressure;
      note_pressure(h, t, pressure);
      held_ = h;
    }
    r.grasp = e;
  }

  last_step_s_ = t;
  have_step_ = true;
  last_velocity_m_s_ = flange_velocity_m_s;
  return r;
}

}  // namespace softpick::sim
