#include "softpick/camera/session_recorder.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <condition_variable>
#include <deque>
#include <fstream>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <sstream>
#include <thread>

#include "softpick/core/atomic_file.hpp"
#include "softpick/core/errors.hpp"

namespace softpick {
namespace fs = std::filesystem;

namespace {

constexpr const char* kHeader = "index,robot_time_s,x_m,y_m,z_m,rx_rad,ry_rad,rz_rad,encoder_count,camera,image";

std::string read_whole_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw InputError(fmt::format("session recorder: cannot read '{}' to copy it into the session", p.string()));
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string csv_safe(std::string s) {
  for (char& c : s)
    if (c == ',' || c == '\n' || c == '\r') c = '_';
  return s;
}

struct Item {
  Frame frame;
  std::optional<UrPose> pose;
  std::optional<std::int64_t> encoder;
};

}  // namespace

struct SessionRecorder::Impl {
  fs::path folder;
  std::size_t capacity = 0;
  PngEncoding png = PngEncoding::Stored;
  std::ofstream csv;

  mutable std::mutex mu;
  std::condition_variable wake;     // the writer: work or closing
  std::condition_variable settled;  // flush(): queue empty and nothing in flight
  std::deque<Item> queue;
  bool writing = false;
  bool closing = false;
  std::size_t written = 0;
  std::size_t dropped = 0;
  std::string error;
  std::thread writer;

  // Writes one frame; returns the error text, "" on success.
  std::string write(const Item& item, std::size_t number) {
    const std::string name = fmt::format("frame_{:06d}.png", number);
    try {
      write_png(folder / name, item.frame.bgr, png);
    } catch (const std::exception& e) {
      return e.what();
    }
    std::string line = fmt::format("{},{:.17g},", item.frame.index, item.frame.robot_time_s);
    if (item.pose) {
      const UrPose& p = *item.pose;
      line += fmt::format("{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},", p[0], p[1], p[2], p[3], p[4], p[5]);
    } else {
      line += ",,,,,,";
    }
    line += item.encoder ? fmt::format("{},", *item.encoder) : std::string(",");
    line += fmt::format("{},{}\n", csv_safe(item.frame.camera_name), name);
    csv << line;
    csv.flush();  // a crash loses at most the frame being written
    if (!csv) return fmt::format("cannot append to '{}'", (folder / "frames.csv").string());
    return "";
  }

  void run() {
    std::unique_lock lock(mu);
    for (;;) {
      wake.wait(lock, [&] { return !queue.empty() || closing; });
      if (queue.empty()) return;  // closing and drained
      Item item = std::move(queue.front());
      queue.pop_front();
      if (!error.empty()) {  // writing stopped at the first error
        ++dropped;
        if (queue.empty()) settled.notify_all();
        continue;
      }
      writing = true;
      const std::size_t number = written;
      lock.unlock();
      const std::string problem = write(item, number);
      lock.lock();
      writing = false;
      if (problem.empty()) {
        ++written;
      } else {
        ++dropped;
        error = problem;
        spdlog::error("session recorder: {}; recording stopped", problem);
      }
      if (queue.empty()) settled.notify_all();
    }
  }
};

SessionRecorder::SessionRecorder(const fs::path& folder, SessionRecorderOptions options)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.folder = folder;
  m.capacity = options.queue_frames;
  m.png = options.png;
  if (m.capacity == 0) throw InputError("session recorder: queue_frames must be at least 1");
  std::error_code ec;
  if (fs::exists(folder, ec)) {
    if (!fs::is_directory(folder, ec))
      throw InputError(fmt::format("session recorder: '{}' exists and is not a folder", folder.string()));
    if (!fs::is_empty(folder, ec))
      throw InputError(fmt::format("session recorder: '{}' is not empty; a session needs a new or empty folder",
                                   folder.string()));
  }
  fs::create_directories(folder, ec);
  if (ec) throw InputError(fmt::format("session recorder: cannot create '{}': {}", folder.string(), ec.message()));

  std::vector<std::pair<fs::path, fs::path>> copies;  // from, to
  if (!options.config_file.empty()) copies.emplace_back(options.config_file, folder / "config.yaml");
  for (const auto& f : options.copy_files) copies.emplace_back(f, folder / f.filename());
  std::set<fs::path> targets{folder / "frames.csv"};
  for (const auto& [from, to] : copies) {
    if (!targets.insert(to).second)
      throw InputError(fmt::format("session recorder: two files would be copied as '{}' (from '{}')",
                                   to.filename().string(), from.string()));
    write_file_atomically(to, read_whole_file(from));
  }

  m.csv.open(folder / "frames.csv", std::ios::out | std::ios::trunc);
  m.csv << kHeader << '\n';
  m.csv.flush();
  if (!m.csv) throw InputError(fmt::format("session recorder: cannot write '{}'", (folder / "frames.csv").string()));
  m.writer = std::thread([&m] { m.run(); });
}

SessionRecorder::~SessionRecorder() {
  {
    std::lock_guard lock(impl_->mu);
    impl_->closing = true;
  }
  impl_->wake.notify_all();
  if (impl_->writer.joinable()) impl_->writer.join();
}

bool SessionRecorder::submit(const Frame& frame, const std::optional<UrPose>& flange_pose,
                             std::optional<std::int64_t> encoder_count) {
  if (frame.bgr.empty() || frame.bgr.type() != CV_8UC3)
    throw InputError(fmt::format("session recorder: frame {} is {}x{} of OpenCV type {}, a non-empty CV_8UC3 image expected",
                                 frame.index, frame.bgr.cols, frame.bgr.rows, frame.bgr.type()));
  if (!std::isfinite(frame.robot_time_s))
    throw InputError(fmt::format("session recorder: frame {} has robot time {}", frame.index, frame.robot_time_s));
  if (flange_pose && !is_finite(*flange_pose))
    throw InputError(fmt::format("session recorder: frame {} has flange pose {}", frame.index, format_ur_pose(*flange_pose)));
  Impl& m = *impl_;
  {
    std::lock_guard lock(m.mu);
    if (m.queue.size() >= m.capacity || !m.error.empty()) {
      ++m.dropped;
      return false;
    }
    m.queue.push_back(Item{frame, flange_pose, encoder_count});
  }
  m.wake.notify_one();
  return true;
}

void SessionRecorder::flush() {
  std::unique_lock lock(impl_->mu);
  impl_->settled.wait(lock, [&] { return impl_->queue.empty() && !impl_->writing; });
}

std::size_t SessionRecorder::frames_written() const {
  std::lock_guard lock(impl_->mu);
  return impl_->written;
}

std::size_t SessionRecorder::frames_dropped() const {
  std::lock_guard lock(impl_->mu);
  return impl_->dropped;
}

std::string SessionRecorder::error() const {
  std::lock_guard lock(impl_->mu);
  return impl_->error;
}

const fs::path& SessionRecorder::folder() const noexcept { return impl_->folder; }

}  // namespace softpick
