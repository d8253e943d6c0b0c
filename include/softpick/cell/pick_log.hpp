#pragma once
// The pick log: one JSON object per line per grasp attempt — time, fruit (track)
// id, pixel, base-frame estimate, the plan, the outcome, the time spent in
// each state and the feedback stage's decisions. Each line is written whole, flushed and synced to disk before
// append() returns, so a crash loses nothing already logged. A record that cannot
// be written (disk full, I/O error) is left out whole: the file is cut back to the
// end of the previous line, so it never holds a partial or merged line, and the
// loss is counted (failed_records()) and logged instead of stopping the cell.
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
  double robot_time_s = 0;             ///< when the attempt ended
  std::string wall_time;               ///< ISO 8601 UTC; empty: append() stamps the current time
  int fruit_id = 0;                    ///< track id
  Eigen::Vector2d pixel{0, 0};         ///< last detection's centroid
  Eigen::Vector3d estimate_m{0, 0, 0}; ///< base-frame estimate at plan time
  std::optional<GraspPlan> plan;
  std::string outcome;                 ///< "grasped", "verified_missed", "aborted", "fault: …"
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
  /// The JSON line for a record (no newline).
  static std::string to_json_line(const PickRecord& record);

 private:
  std::filesystem::path path_;
  std::mutex mutex_;  // one record at a time: the cut-back assumes no write in between
  int fd_ = -1;
  std::atomic<std::uint64_t> failed_{0};
  // The file could not be cut back after a failed record, so it may end in a
  // partial line: the next record starts on a new line to stay whole itself.
  bool start_with_newline_ = false;
};

}  // namespace softpick
