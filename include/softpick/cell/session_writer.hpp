#pragma once
// The cell's side of a recording session (`softpick run --record DIR`): what the
// cell made of every frame (plans.jsonl, frame_result_json lines) and the state
// it planned from (plan_context.csv), so `softpick dry-run` can replay the
// session and reproduce the plans line for line. The frames themselves are the
// SessionRecorder's.
//
// Formatting and writing happen on a thread of its own: submit() copies the
// result into a queue and returns, so the control loop never waits for the
// disk. Lines are flushed after every batch, so a crash loses at most what was
// still queued. close() (and the destructor) writes everything queued, then
// joins. When the disk cannot keep up for kMaxQueued frames, frames are dropped,
// counted and logged — never waited for. A failed write (a full disk) is logged
// with its reason once; from then on every frame's plans are counted lost
// (frames_lost(), which the run summary reports), and the loop goes on.
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>

#include "softpick/cell/frame_pipeline.hpp"
#include "softpick/cell/frame_report.hpp"

namespace softpick {

class SessionWriter {
 public:
  static constexpr std::size_t kMaxQueued = 4096;

  /// Opens (appends to) plans.jsonl and plan_context.csv in `folder` and writes
  /// the CSV header. Throws Error naming the file when it cannot be opened.
  explicit SessionWriter(const std::filesystem::path& folder);
  ~SessionWriter();
  SessionWriter(const SessionWriter&) = delete;
  SessionWriter& operator=(const SessionWriter&) = delete;

  /// Queues one frame's result and planning context. Never blocks on I/O.
  void submit(const FrameResult& result, std::uint64_t frame_index, const PlanContext& context);
  /// Writes everything queued, flushes and stops the thread. Idempotent.
  void close() noexcept;
  /// Frames dropped because the queue was full.
  std::uint64_t dropped() const;
  /// Frames whose plans are not (or not surely) on disk: dropped, or lost to a failed write.
  std::uint64_t frames_lost() const;

 private:
  struct Item {
    FrameResult result;
    std::uint64_t index = 0;
    PlanContext context;
  };
  void run();

  std::filesystem::path folder_;
  std::ofstream plans_, contexts_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<Item> queue_;
  bool closing_ = false;
  bool failed_ = false;    // a write failed: nothing more is written
  bool reported_ = false;  // close() logged the loss
  std::uint64_t dropped_ = 0;
  std::uint64_t lost_ = 0;
  std::thread thread_;
};

}  // namespace softpick
