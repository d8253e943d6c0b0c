#include "softpick/cell/session_writer.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cerrno>
#include <cstring>

#include "softpick/core/errors.hpp"

namespace softpick {

SessionWriter::SessionWriter(const std::filesystem::path& folder) : folder_(folder) {
  plans_.open(folder / "plans.jsonl", std::ios::app);
  if (!plans_) throw Error(fmt::format("recording: cannot write {}", (folder / "plans.jsonl").string()));
  contexts_.open(folder / "plan_context.csv", std::ios::app);
  if (!contexts_) throw Error(fmt::format("recording: cannot write {}", (folder / "plan_context.csv").string()));
  contexts_ << plan_context_csv_header() << "\n";
  contexts_.flush();
  thread_ = std::thread([this] { run(); });
}

SessionWriter::~SessionWriter() { close(); }

void SessionWriter::submit(const FrameResult& result, std::uint64_t frame_index, const PlanContext& context) {
  {
    std::lock_guard lock(mutex_);
    if (failed_) {
      ++lost_;  // the files are broken: counted, never waited for
      return;
    }
    if (closing_) return;
    if (queue_.size() >= kMaxQueued) {
      ++lost_;
      if (dropped_++ == 0)
        spdlog::error("recording: the disk does not keep up with plans into {}: frames dropped", folder_.string());
      return;
    }
    queue_.push_back(Item{result, frame_index, context});
  }
  wake_.notify_one();
}

void SessionWriter::run() {
  std::deque<Item> batch;
  for (;;) {
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [&] { return closing_ || !queue_.empty(); });
      if (queue_.empty() && closing_) return;
      batch.swap(queue_);
    }
    const std::size_t batch_size = batch.size();
    for (const Item& it : batch) {
      plans_ << frame_result_json(it.result, it.index) << "\n";
      contexts_ << plan_context_csv_line(it.index, it.context) << "\n";
    }
    batch.clear();
    plans_.flush();
    contexts_.flush();
    if (!plans_ || !contexts_) {
      // The batch may be partly on disk; the frames of it are counted lost,
      // as is every frame submitted from now on.
      const int err = errno;
      std::lock_guard lock(mutex_);
      lost_ += batch_size + queue_.size();
      queue_.clear();
      failed_ = true;
      spdlog::error("recording: writing plans into {} failed ({}); the plans of later frames are counted lost, not "
                    "written",
                    folder_.string(), err != 0 ? std::strerror(err) : "stream error");
      return;
    }
  }
}

void SessionWriter::close() noexcept {
  {
    std::lock_guard lock(mutex_);
    closing_ = true;
  }
  wake_.notify_one();
  if (thread_.joinable()) thread_.join();
  std::lock_guard lock(mutex_);
  if (lost_ > 0 && !reported_) {
    reported_ = true;
    spdlog::warn("recording: the plans of {} frames were not written into {} ({})", lost_, folder_.string(),
                 failed_ ? "a write failed" : "the disk was too slow");
  }
}

std::uint64_t SessionWriter::dropped() const {
  std::lock_guard lock(mutex_);
  return dropped_;
}

std::uint64_t SessionWriter::frames_lost() const {
  std::lock_guard lock(mutex_);
  return lost_;
}

}  // namespace softpick
