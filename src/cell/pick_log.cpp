#include "softpick/cell/pick_log.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <ctime>

#include "softpick/core/errors.hpp"
#include "softpick/core/json_writer.hpp"
#include "softpick/core/pose.hpp"

namespace softpick {
namespace {

template <typename Vector>
void write_vector(JsonWriter& w, std::string_view key, const Vector& v) {
  w.key(key).begin_array();
  for (Eigen::Index i = 0; i < v.size(); ++i) w.value(static_cast<double>(v(i)));
  w.end_array();
}

void write_pose(JsonWriter& w, std::string_view key, const Eigen::Isometry3d& T) {
  // UR pose vectors, as everywhere at the link and in the config.
  w.key(key).array(ur_pose_from_isometry(T));
}

void write_plan(JsonWriter& w, const GraspPlan& p) {
  w.begin_object();
  w.field("track_id", p.track_id);
  w.field("plan_time_s", p.plan_time_s);
  w.field("diameter_mm", p.diameter_mm);
  w.field("inflate_s", p.inflate_s);
  write_vector(w, "fruit_at_plan_m", p.fruit_at_plan_m);
  write_vector(w, "belt_velocity_m_s", p.belt_velocity_m_s);
  w.field("moving", p.moving);
  w.field("intercept_time_s", p.intercept_time_s);
  w.field("valve_on_time_s", p.valve_on_time_s);
  w.field("closed_time_s", p.closed_time_s);
  w.field("lift_time_s", p.lift_time_s);
  write_vector(w, "grasp_point_m", p.grasp_point_m);
  write_pose(w, "approach_flange", p.approach_flange);
  write_pose(w, "grasp_flange", p.grasp_flange);
  write_pose(w, "lift_flange", p.lift_flange);
  write_pose(w, "bin_flange", p.bin_flange);
  write_pose(w, "look_flange", p.look_flange);
  w.field("ideal_cycle_s", p.ideal_cycle_s);
  w.end_object();
}

std::string utc_now_iso8601() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t secs = std::chrono::system_clock::to_time_t(now);
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000;
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
  return fmt::format("{}.{:03d}Z", buf, static_cast<int>(ms));
}

}  // namespace

PickLog::PickLog(const std::filesystem::path& path) : path_(path) {
  if (path.empty()) throw InputError("pick log path is empty");
  std::error_code ec;
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path(), ec);
  if (ec)
    throw InputError(fmt::format("cannot create the folder of pick log '{}': {}", path.string(), ec.message()));
  file_ = std::fopen(path.c_str(), "a");
  if (file_ == nullptr)
    throw InputError(fmt::format("cannot open pick log '{}' for appending: {}", path.string(), std::strerror(errno)));
}

PickLog::~PickLog() {
  if (file_) std::fclose(file_);
}

void PickLog::append(const PickRecord& record) {
  PickRecord stamped = record;
  if (stamped.wall_time.empty()) stamped.wall_time = utc_now_iso8601();
  const std::string line = to_json_line(stamped) + '\n';
  if (std::fwrite(line.data(), 1, line.size(), file_) != line.size() || std::fflush(file_) != 0)
    throw Error(fmt::format("cannot write to pick log '{}': {}", path_.string(), std::strerror(errno)));
  // EINVAL: the file cannot be synced (a pipe or terminal); there is nothing to lose on a crash.
  if (::fsync(::fileno(file_)) != 0 && errno != EINVAL)
    throw Error(fmt::format("cannot sync pick log '{}' to disk: {}", path_.string(), std::strerror(errno)));
}

std::string PickLog::to_json_line(const PickRecord& r) {
  JsonWriter w;
  w.begin_object();
  w.field("robot_time_s", r.robot_time_s);
  w.field("wall_time", r.wall_time);
  w.field("fruit_id", r.fruit_id);
  write_vector(w, "pixel", r.pixel);
  write_vector(w, "estimate_m", r.estimate_m);
  w.key("plan");
  if (r.plan) write_plan(w, *r.plan);
  else w.null();
  w.field("outcome", r.outcome);
  w.key("state_s").begin_object();
  for (const auto& [state, seconds] : r.state_s) w.field(state, seconds);
  w.end_object();
  w.key("feedback").begin_array();
  for (const auto& e : r.feedback) {
    w.begin_object();
    w.field("robot_time_s", e.robot_time_s);
    w.field("action", e.action);
    w.field("reason", e.reason);
    w.end_object();
  }
  w.end_array();
  w.end_object();
  return w.str();
}

}  // namespace softpick
