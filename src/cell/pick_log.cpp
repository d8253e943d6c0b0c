#include "softpick/cell/pick_log.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <ctime>

#include "softpick/core/atomic_file.hpp"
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
  // A raw O_APPEND descriptor, not stdio: a FILE* keeps the unwritten tail of a
  // failed fwrite in its buffer and writes it before the next record, merging
  // half a line into the next one once the disk has room again.
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd_ < 0)
    throw InputError(fmt::format("cannot open pick log '{}' for appending: {}", path.string(), std::strerror(errno)));
}

PickLog::~PickLog() {
  if (fd_ >= 0) ::close(fd_);
}

bool PickLog::append(const PickRecord& record) {
  std::string line;
  try {
    PickRecord stamped = record;
    if (stamped.wall_time.empty()) stamped.wall_time = utc_now_iso8601();
    line = to_json_line(stamped) + '\n';
  } catch (const std::exception& e) {
    failed_.fetch_add(1);
    try {
      spdlog::warn("pick log '{}': record of fruit {} not written: {}", path_.string(), record.fruit_id, e.what());
    } catch (...) {
    }
    return false;
  }

  std::lock_guard lock(mutex_);
  if (start_with_newline_) line.insert(line.begin(), '\n');
  // Where this record starts; with one writer per file (the cell) nothing else
  // appends in between, so cutting back to it removes exactly this record.
  struct stat st {};
  const bool know_start = ::fstat(fd_, &st) == 0;
  const off_t start = know_start ? st.st_size : 0;

  int err = 0;
  const char* what = "write";
  std::size_t done = 0;
  while (done < line.size()) {
    const ssize_t n = detail::file_write(fd_, line.data() + done, line.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      err = n == 0 ? ENOSPC : errno;  // no progress on a non-empty buffer: the disk is full
      break;
    }
    done += static_cast<std::size_t>(n);
  }
  // EINVAL: the file cannot be synced (a pipe, a terminal, /dev/null): nothing to lose on a crash.
  if (err == 0 && detail::file_fsync(fd_) != 0 && errno != EINVAL) {
    // A failed fsync (ENOSPC on delayed allocation, EIO) leaves it unknown what
    // reached the disk: the record is taken back like one that failed to write.
    err = errno;
    what = "sync";
  }
  if (err == 0) {
    start_with_newline_ = false;
    return true;
  }

  failed_.fetch_add(1);
  // Nothing written: nothing to take back. Otherwise cut the file back to where the record started.
  const bool sync_failed = std::string_view(what) == "sync";
  bool cut_back = true;
  if (done > 0 || sync_failed) cut_back = know_start && ::ftruncate(fd_, start) == 0;
  // A partial line that could not be removed is ended by the next record's newline.
  if (!cut_back) start_with_newline_ = true;
  try {
    spdlog::warn("pick log '{}': record of fruit {} not written ({} failed: {}); {} record(s) lost so far{}",
                 path_.string(), record.fruit_id, what, std::strerror(err), failed_.load(),
                 cut_back ? "" : "; the file may end in a partial line");
  } catch (...) {
  }
  return false;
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
