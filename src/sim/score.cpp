#include "softpick/sim/score.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "softpick/core/atomic_file.hpp"
#include "softpick/core/statistics.hpp"
#include "softpick/core/json_writer.hpp"

namespace softpick::sim {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

void write_point(JsonWriter& w, std::string_view key, const std::optional<Eigen::Vector3d>& p) {
  w.key(key);
  if (!p) {
    w.null();
    return;
  }
  w.begin_array().value((*p).x()).value((*p).y()).value((*p).z()).end_array();
}

void write_optional(JsonWriter& w, std::string_view key, const std::optional<double>& v) {
  w.key(key);
  if (v) w.value(*v);
  else w.null();
}
}  // namespace

const char* to_string(Fate f) noexcept {
  switch (f) {
    case Fate::picked: return "picked";
    case Fate::damaged: return "damaged";
    case Fate::dropped: return "dropped";
    case Fate::missed: return "missed";
    case Fate::knocked: return "knocked";
    case Fate::left_belt: return "left_belt";
  }
  return "?";
}

std::optional<double> FateRecord::loc_err_mm() const {
  if (!fruit_centre_m || !grasp_point_m) return std::nullopt;
  return ((*fruit_centre_m).head<2>() - (*grasp_point_m).head<2>()).norm() * 1e3;
}

bool BinRegion::contains(const Eigen::Vector3d& p_m) const {
  const Eigen::Vector2d d = (p_m.head<2>() - centre_xy_m).cwiseAbs();
  return d.x() <= half_size_xy_m.x() && d.y() <= half_size_xy_m.y() && p_m.z() >= top_z_m;
}

Fate fate_of_release(const ReleaseEvent& release, const BinRegion& bin) {
  if (release.damaged) return Fate::damaged;
  if (release.cause == ReleaseCause::vented && bin.contains(release.fruit_centre_m)) return Fate::picked;
  return Fate::dropped;
}

double percentile_nearest_rank(std::vector<double> values, double q) {
  return softpick::percentile_nearest_rank(std::move(values), q);
}

double median(std::vector<double> values) { return softpick::median(std::move(values)); }

void Score::record(FateRecord r) { records_.push_back(std::move(r)); }

ScoreReport Score::report() const {
  ScoreReport s;
  s.fruit_seen = fruit_seen_;
  s.duration_s = duration_s_;
  std::vector<double> errors_mm;
  std::vector<double> pick_times_s;
  for (const auto& r : records_) {
    switch (r.fate) {
      case Fate::picked: ++s.picked; break;
      case Fate::damaged: ++s.damaged; break;
      case Fate::dropped: ++s.dropped; break;
      case Fate::missed: ++s.missed; break;
      case Fate::knocked: ++s.knocked; break;
      case Fate::left_belt: ++s.left_belt; break;
    }
    const bool captured = r.fate == Fate::picked || r.fate == Fate::damaged || r.fate == Fate::dropped;
    if (captured) {
      if (const auto e = r.loc_err_mm()) errors_mm.push_back(*e);
    }
    if (r.fate == Fate::picked) pick_times_s.push_back(r.time_s);
  }
  s.success_rate = s.fruit_seen > 0 ? static_cast<double>(s.picked) / s.fruit_seen : 0.0;
  s.picks_per_min = s.duration_s > 0 ? s.picked * 60.0 / s.duration_s : 0.0;
  s.loc_err_count = static_cast<int>(errors_mm.size());
  s.loc_err_mm_mean = errors_mm.empty() ? kNaN
                                        : std::accumulate(errors_mm.begin(), errors_mm.end(), 0.0) /
                                              static_cast<double>(errors_mm.size());
  s.loc_err_mm_p95 = percentile_nearest_rank(errors_mm, 0.95);
  s.loc_err_mm_max = errors_mm.empty() ? kNaN : *std::max_element(errors_mm.begin(), errors_mm.end());
  std::sort(pick_times_s.begin(), pick_times_s.end());
  std::vector<double> cycles_s;
  for (std::size_t i = 1; i < pick_times_s.size(); ++i) cycles_s.push_back(pick_times_s[i] - pick_times_s[i - 1]);
  s.cycle_count = static_cast<int>(cycles_s.size());
  s.cycle_time_s_median = median(cycles_s);
  s.cycle_time_s_p95 = percentile_nearest_rank(cycles_s, 0.95);
  return s;
}

std::string Score::to_json() const {
  const ScoreReport s = report();
  JsonWriter w;
  w.begin_object();
  w.field("fruit_seen", s.fruit_seen);
  w.field("picked", s.picked);
  w.field("success_rate", s.success_rate);
  w.field("damaged", s.damaged);
  w.field("dropped", s.dropped);
  w.field("missed", s.missed);
  w.field("knocked", s.knocked);
  w.field("left_belt", s.left_belt);
  w.field("duration_s", s.duration_s);
  w.field("picks_per_min", s.picks_per_min);
  w.field("loc_err_count", s.loc_err_count);
  w.field("loc_err_mm_mean", s.loc_err_mm_mean);
  w.field("loc_err_mm_p95", s.loc_err_mm_p95);
  w.field("loc_err_mm_max", s.loc_err_mm_max);
  w.field("cycle_count", s.cycle_count);
  w.field("cycle_time_s_median", s.cycle_time_s_median);
  w.field("cycle_time_s_p95", s.cycle_time_s_p95);
  w.key("records").begin_array();
  for (const auto& r : records_) {
    w.begin_object();
    w.field("fruit_id", r.fruit_id);
    w.field("fate", to_string(r.fate));
    w.field("time_s", r.time_s);
    w.field("fruit_type", r.fruit_type);
    write_optional(w, "grasp_time_s", r.grasp_time_s);
    write_point(w, "fruit_centre_m", r.fruit_centre_m);
    write_point(w, "grasp_point_m", r.grasp_point_m);
    write_optional(w, "loc_err_mm", r.loc_err_mm());
    w.end_object();
  }
  w.end_array();
  w.end_object();
  return w.str() + "\n";
}

std::string Score::summary() const {
  const ScoreReport s = report();
  auto mm = [](double v) { return std::isfinite(v) ? fmt::format("{:.1f}", v) : std::string("-"); };
  auto sec = [](double v) { return std::isfinite(v) ? fmt::format("{:.2f}", v) : std::string("-"); };
  return fmt::format(
      "fruit seen {}  picked {} ({:.1f} %)  damaged {}  dropped {}  missed {}  knocked {}  left belt {}\n"
      "picks/min {:.1f} over {:.1f} s\n"
      "localisation error [mm] over {} grasps: mean {}  p95 {}  max {}\n"
      "cycle time [s] over {} cycles: median {}  p95 {}\n",
      s.fruit_seen, s.picked, 100.0 * s.success_rate, s.damaged, s.dropped, s.missed, s.knocked, s.left_belt,
      s.picks_per_min, s.duration_s, s.loc_err_count, mm(s.loc_err_mm_mean), mm(s.loc_err_mm_p95),
      mm(s.loc_err_mm_max), s.cycle_count, sec(s.cycle_time_s_median), sec(s.cycle_time_s_p95));
}

void Score::write_json(const std::filesystem::path& path) const { write_file_atomically(path, to_json()); }

}  // namespace softpick::sim
