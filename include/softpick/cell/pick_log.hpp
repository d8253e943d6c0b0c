#pragma once
// The pick log: one JSON object per line per grasp attempt — time, fruit (track)
// id, pixel, base-frame estimate, the plan, the outcome, the time spent in
// each state and the feedback stage's decisions. Each line is written whole, flushed and synced to disk before
// append() returns, so a crash loses nothing already logged. A record that cannot
// be written (disk full, I/O error) is left out whole: the file is cut back to the
// end of the previous line, so it never holds a partial or merged line, and the
// loss is counted (failed_records()) and logged instead of stopping the cell.
//
// Attempt ids and the write-ahead line. Every attempt has an id, the first key of
// each of its lines: "<run id>-<n>", the run id made once per PickLog from the UTC
// time (ms) and the process id (next_attempt_id()), n counting from 1, so ids are
// unique across runs and restarts. An attempt's lines, all with its id:
//   1. "outcome":"started" — written (and synced) when the cell enters GRASP for
//      the plan, before the arm moves for it: fruit id, pixel, estimate, plan,
//      robot_time_s the time the attempt started;
//   2. its end — exactly one line with any other outcome ("placed", "aborted",
//      "refused: …", "fault: …", or "interrupted: …" written by
//      recover_interrupted_attempts() after a restart when the controller was
//      killed during the attempt);
//   3. optionally "outcome":"verified_missed" — the next look judged the placed
//      attempt a miss: the verdict reuses the id of the attempt it judges. It is
//      not an end (the attempt had ended, "placed"), and never written for an
//      attempt that did not end "placed".
// Lines without an "id" (logs from before ids) are attempts nothing can recover.
#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "softpick/cell/grasp_planner.hpp"

namespace softpick {

/// A decision of the grasp's feedback stage other than "keep" (ease, abort), with
/// the measure that caused it.
struct FeedbackEvent {
  double robot_time_s = 0;
  std::string action;  ///< "reduce_pressure", "abort"
  std::string reason;  ///< "indentation 2.3 mm ≥ ease_at 2.0 mm (frame 14)"
};

struct PickRecord {
  std::string id;                      ///< the attempt's id (see above); the line's first key
  double robot_time_s = 0;             ///< when the attempt ended
  std::string wall_time;               ///< ISO 8601 UTC; empty: append() stamps the current time
  int fruit_id = 0;                    ///< track id
  Eigen::Vector2d pixel{0, 0};         ///< last detection's centroid
  Eigen::Vector3d estimate_m{0, 0, 0}; ///< base-frame estimate at plan time
  std::optional<GraspPlan> plan;
  std::string outcome;                 ///< "started", "placed", "verified_missed", "aborted", "fault: …", "interrupted: …"
  std::map<std::string, double> state_s;  ///< seconds spent per state during this attempt
  std::vector<FeedbackEvent> feedback;     ///< the feedback stage's decisions during the grasp
};

class PickLog {
 public:
  /// Opens (appends to) the file, creating its folder. Throws Error naming the path.
  explicit PickLog(const std::filesystem::path& path);
  ~PickLog();
  PickLog(const PickLog&) = delete;
  PickLog& operator=(const PickLog&) = delete;
  /// Writes one line and syncs it. Never throws for a failed write: the record is
  /// then not in the file at all, failed_records() counts it and a warning naming
  /// the file and the system error is logged. Returns whether the record was written.
  bool append(const PickRecord& record);
  /// Records that could not be written since the log was opened.
  std::uint64_t failed_records() const noexcept { return failed_.load(); }
  const std::filesystem::path& path() const noexcept { return path_; }
  /// This log's run id: UTC time and process id (and a count when one process opens several logs).
  const std::string& run_id() const noexcept { return run_id_; }
  /// "<run id>-<n>", n = 1, 2, … : the id of the next attempt. Thread-safe.
  std::string next_attempt_id();
  /// The JSON line for a record (no newline).
  static std::string to_json_line(const PickRecord& record);

 private:
  std::filesystem::path path_;
  std::string run_id_;
  std::atomic<std::uint64_t> attempts_{0};
  std::mutex mutex_;  // one record at a time: the cut-back assumes no write in between
  int fd_ = -1;
  std::atomic<std::uint64_t> failed_{0};
  // The file could not be cut back after a failed record, so it may end in a
  // partial line: the next record starts on a new line to stay whole itself.
  bool start_with_newline_ = false;
};

/// The outcome of an attempt that has a "started" line and no end in any pick log.
inline constexpr const char* kInterruptedOutcome =
    "interrupted: the controller stopped during this attempt (no end was recorded)";

/// An attempt found without an end by recover_interrupted_attempts().
struct InterruptedAttempt {
  std::filesystem::path file;  ///< the log holding its "started" line
  std::string id;
  bool written = false;        ///< whether its "interrupted" record reached `into`
};

/// Recovery after a restart: scans every pick log `folder/picks-*.jsonl` (the
/// current one, `into`, included — call this before the new run logs an attempt;
/// attempts of `into`'s own run are never taken) for attempt ids with a "started"
/// line and no ending line in any of them, and appends to `into`, for each, a record
/// with that id, outcome kInterruptedOutcome, the started line's fruit id, pixel,
/// estimate and robot time (plan null: it is on the started line), and logs a
/// warning naming the file and the id. A line that does not parse (a torn last
/// line, a foreign line) is skipped with a warning naming the file and the line;
/// an unreadable file likewise. Never throws for what it reads. Returns the
/// attempts found, in file (name) order then line order.
std::vector<InterruptedAttempt> recover_interrupted_attempts(const std::filesystem::path& folder, PickLog& into);

}  // namespace softpick
