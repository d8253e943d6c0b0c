#include "softpick/cell/pick_log.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>
#include <unistd.h>

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <ctime>
#include <fstream>
#include <set>
#include <string_view>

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

/// The current UTC time as strftime `format`, then ".mmmZ".
std::string utc_now(const char* format) {
  const auto now = std::chrono::system_clock::now();
  const std::time_t secs = std::chrono::system_clock::to_time_t(now);
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000;
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, format, &tm);
  return fmt::format("{}.{:03d}Z", buf, static_cast<int>(ms));
}

std::string utc_now_iso8601() { return utc_now("%Y-%m-%dT%H:%M:%S"); }

/// "<UTC yyyymmddThhmmss.mmmZ>-<pid>", and ".<k>" for the k-th log (k ≥ 2) one process opens.
std::string make_run_id() {
  static std::atomic<int> logs_opened{0};
  const int k = logs_opened.fetch_add(1) + 1;
  return fmt::format("{}-{}{}", utc_now("%Y%m%dT%H%M%S"), static_cast<long>(::getpid()),
                     k > 1 ? fmt::format(".{}", k) : std::string());
}

/// What recovery needs of a line: whether it is one whole JSON object, and its
/// top-level "id" and "outcome" strings. A scan, not a parse: a log holds many
/// lines and only the few without an end are parsed in full.
struct LineFields {
  bool whole = false;
  std::string id, outcome;
};

LineFields scan_line(std::string_view line) {
  LineFields f;
  while (!line.empty() && (line.back() == '\r' || line.back() == ' ' || line.back() == '\t')) line.remove_suffix(1);
  if (line.size() < 2 || line.front() != '{' || line.back() != '}') return f;
  int depth = 0;
  std::string key, text;
  bool in_string = false, escaped = false, collecting = false, expect_value = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (in_string) {
      if (escaped) {
        escaped = false;
        if (collecting) {
          switch (c) {
            case 'n': text += '\n'; break;
            case 't': text += '\t'; break;
            case 'r': text += '\r'; break;
            case 'b': text += '\b'; break;
            case 'f': text += '\f'; break;
            case 'u': text += "\\u"; break;  // kept as written: ids and outcomes compared here are ASCII
            default: text += c;
          }
        }
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
        if (collecting) {
          collecting = false;
          std::size_t j = i + 1;
          while (j < line.size() && (line[j] == ' ' || line[j] == '\t')) ++j;
          if (!expect_value && j < line.size() && line[j] == ':') {
            key = text;
            expect_value = true;
          } else if (expect_value) {
            if (key == "id") f.id = text;
            if (key == "outcome") f.outcome = text;
            expect_value = false;
          }
        }
      } else if (collecting) {
        text += c;
      }
      continue;
    }
    switch (c) {
      case '"':
        in_string = true;
        collecting = depth == 1;
        text.clear();
        break;
      case '{':
      case '[':
        ++depth;
        if (depth == 2) expect_value = false;  // an object or array value at the top level
        break;
      case '}':
      case ']':
        if (--depth < 0) return f;
        if (depth == 0 && i + 1 != line.size()) return f;  // something after the object
        break;
      case ',':
        if (depth == 1) expect_value = false;
        break;
      default:
        break;
    }
  }
  f.whole = depth == 0 && !in_string;
  if (!f.whole) f.id.clear(), f.outcome.clear();
  return f;
}

/// The interrupted record of a started line: its id, fruit, pixel, estimate, start time.
PickRecord interrupted_record(const std::string& id, const std::string& started_line) {
  PickRecord rec;
  rec.id = id;
  rec.outcome = kInterruptedOutcome;
  try {
    const YAML::Node j = YAML::Load(started_line);  // JSON is YAML
    if (j["robot_time_s"] && j["robot_time_s"].IsScalar()) rec.robot_time_s = j["robot_time_s"].as<double>();
    if (j["fruit_id"] && j["fruit_id"].IsScalar()) rec.fruit_id = j["fruit_id"].as<int>();
    if (j["pixel"] && j["pixel"].IsSequence() && j["pixel"].size() == 2)
      rec.pixel = {j["pixel"][0].as<double>(), j["pixel"][1].as<double>()};
    if (j["estimate_m"] && j["estimate_m"].IsSequence() && j["estimate_m"].size() == 3)
      rec.estimate_m = {j["estimate_m"][0].as<double>(), j["estimate_m"][1].as<double>(),
                        j["estimate_m"][2].as<double>()};
  } catch (const std::exception& e) {
    spdlog::warn("pick log: the started line of attempt {} does not parse ({}): its interrupted record carries "
                 "only the id",
                 id, e.what());
  }
  return rec;
}

}  // namespace

std::vector<InterruptedAttempt> recover_interrupted_attempts(const std::filesystem::path& folder, PickLog& into) {
  namespace fs = std::filesystem;
  std::vector<InterruptedAttempt> found;
  std::vector<fs::path> files;
  std::error_code ec;
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.rfind("picks-", 0) == 0 && name.size() > 12 && name.ends_with(".jsonl")) files.push_back(it->path());
  }
  if (ec && ec != std::errc::no_such_file_or_directory)
    spdlog::warn("pick log recovery: cannot list '{}': {}", folder.string(), ec.message());
  std::sort(files.begin(), files.end(), [](const fs::path& a, const fs::path& b) {
    return a.filename().string() < b.filename().string();
  });

  const std::string own_prefix = into.run_id() + "-";
  struct Started {
    fs::path file;
    std::string line;
  };
  std::vector<std::pair<std::string, Started>> started;  // in file, then line order
  std::set<std::string> started_ids, ended_ids;
  for (const auto& file : files) {
    std::ifstream in(file, std::ios::binary);
    if (!in) {
      spdlog::warn("pick log recovery: cannot read '{}': {}", file.string(), std::strerror(errno));
      continue;
    }
    std::string line;
    for (std::size_t number = 1; std::getline(in, line); ++number) {
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      const LineFields f = scan_line(line);
      if (!f.whole) {
        spdlog::warn("pick log recovery: '{}' line {} is not a whole record (torn by a crash?): skipped",
                     file.string(), number);
        continue;
      }
      if (f.id.empty()) continue;  // a record from before attempt ids
      if (f.outcome == "started") {
        if (f.id.rfind(own_prefix, 0) == 0) continue;  // this run's own attempt, in progress
        if (started_ids.insert(f.id).second) started.push_back({f.id, Started{file, line}});
      } else if (f.outcome != "verified_missed") {
        ended_ids.insert(f.id);
      }
    }
  }

  for (const auto& [id, s] : started) {
    if (ended_ids.count(id)) continue;
    InterruptedAttempt a{s.file, id, false};
    a.written = into.append(interrupted_record(id, s.line));
    spdlog::warn("pick log '{}': attempt {} started and has no end (the controller stopped during it): {} in '{}'",
                 s.file.string(), id, a.written ? "recorded as interrupted" : "its interrupted record could NOT be written",
                 into.path().string());
    found.push_back(std::move(a));
  }
  return found;
}

PickLog::PickLog(const std::filesystem::path& path) : path_(path), run_id_(make_run_id()) {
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

std::string PickLog::next_attempt_id() { return fmt::format("{}-{}", run_id_, attempts_.fetch_add(1) + 1); }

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
  w.field("id", r.id);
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
