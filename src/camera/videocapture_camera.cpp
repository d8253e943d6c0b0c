#include "softpick/camera/videocapture_camera.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <opencv2/videoio.hpp>
#include <thread>

#include "softpick/core/errors.hpp"

namespace softpick {

namespace {

using Clock = std::chrono::steady_clock;

bool all_digits(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](unsigned char c) { return c >= '0' && c <= '9'; });
}

std::string api_name(int api) {
  switch (api) {
    case cv::CAP_V4L2: return "V4L2";
    case cv::CAP_GSTREAMER: return "GStreamer";
    default: return "any backend";
  }
}

Clock::duration to_duration(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

}  // namespace

struct VideoCaptureCamera::Impl {
  VideoCaptureOptions options;
  RobotClock clock;
  cv::VideoCapture capture;
  std::string where;  // "camera 'name' (source '…', V4L2)", for messages
  std::string backend;
  int width_px = 0;
  int height_px = 0;
  // A video file plays at its own frame rate, like a live camera; a device or
  // stream paces itself (read() blocks until the next frame).
  Clock::duration file_frame_period{0};

  std::mutex mu;
  std::condition_variable cv;
  cv::Mat newest;
  Clock::time_point newest_stamp;
  std::uint64_t newest_seq = 0;    // frames read by the reader thread
  std::uint64_t returned_seq = 0;  // seq of the frame grab() last took
  bool failed = false;
  std::string failure;
  std::atomic<bool> stop{false};

  std::uint64_t next_index = 0;
  std::atomic<std::uint64_t> dropped_without_time{0};
  bool warned_without_time = false;
  std::thread reader;

  void read_loop() {
    Clock::time_point next_due = Clock::now() + file_frame_period;
    while (!stop.load()) {
      if (file_frame_period.count() > 0) {
        std::this_thread::sleep_until(next_due);
        next_due += file_frame_period;
      }
      cv::Mat image;  // fresh each time: the previous one may be held by a caller
      bool ok = false;
      std::string why;
      try {
        ok = capture.read(image) && !image.empty();
        if (!ok) why = "stopped delivering frames (end of stream or device lost)";
      } catch (const cv::Exception& e) {
        why = fmt::format("failed while reading: {}", e.what());
      }
      const Clock::time_point stamp = Clock::now();
      if (ok && (image.cols != width_px || image.rows != height_px || image.type() != CV_8UC3)) {
        ok = false;
        why = fmt::format("changed its frames to {}x{} (type {}), {}x{} BGR expected", image.cols, image.rows,
                          image.type(), width_px, height_px);
      }
      std::lock_guard lock(mu);
      if (!ok) {
        failed = true;
        failure = fmt::format("{} {}", where, why);
        cv.notify_all();
        return;
      }
      newest = image;
      newest_stamp = stamp;
      ++newest_seq;
      cv.notify_all();
    }
  }
};

VideoCaptureCamera::VideoCaptureCamera(VideoCaptureOptions options, RobotClock clock) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.options = std::move(options);
  m.clock = std::move(clock);
  const std::string& source = m.options.source;
  if (!m.clock) throw InputError(fmt::format("camera '{}': no robot clock given", m.options.name));
  if (m.options.width_px <= 0 || m.options.height_px <= 0)
    throw InputError(fmt::format("camera '{}': size {}x{} must be positive", m.options.name, m.options.width_px,
                                 m.options.height_px));

  int api = cv::CAP_ANY;
  if (all_digits(source)) api = cv::CAP_V4L2;
  else if (source.find('!') != std::string::npos) api = cv::CAP_GSTREAMER;
  m.where = fmt::format("camera '{}' (source '{}', {})", m.options.name, source, api_name(api));
  if (source.empty()) throw HardwareError(fmt::format("{}: no source configured", m.where));

  const bool looks_like_path = api == cv::CAP_ANY && source.find("://") == std::string::npos;
  if (looks_like_path && !std::filesystem::exists(source))
    throw HardwareError(fmt::format("{}: '{}' does not exist", m.where, source));

  bool opened = false;
  try {
    opened = api == cv::CAP_V4L2 ? m.capture.open(std::stoi(source), api) : m.capture.open(source, api);
  } catch (const std::exception& e) {
    throw HardwareError(fmt::format("{}: cannot be opened: {}", m.where, e.what()));
  }
  if (!opened || !m.capture.isOpened()) throw HardwareError(fmt::format("{}: cannot be opened", m.where));
  m.backend = m.capture.getBackendName();

  // Requests; a source that cannot change them (a file, a fixed-mode camera)
  // is caught by the size check of the first frame below.
  m.capture.set(cv::CAP_PROP_FRAME_WIDTH, m.options.width_px);
  m.capture.set(cv::CAP_PROP_FRAME_HEIGHT, m.options.height_px);
  if (m.options.exposure >= 0) {
    // V4L2 takes the control's own value (1 = V4L2_EXPOSURE_MANUAL); other
    // backends use OpenCV's legacy convention 0.25 = manual.
    m.capture.set(cv::CAP_PROP_AUTO_EXPOSURE, api == cv::CAP_V4L2 ? 1.0 : 0.25);
    if (!m.capture.set(cv::CAP_PROP_EXPOSURE, m.options.exposure))
      spdlog::warn("{}: exposure {} was not accepted", m.where, m.options.exposure);
  }
  if (m.options.gain >= 0 && !m.capture.set(cv::CAP_PROP_GAIN, m.options.gain))
    spdlog::warn("{}: gain {} was not accepted", m.where, m.options.gain);

  cv::Mat first;
  bool got = false;
  try {
    got = m.capture.read(first) && !first.empty();
  } catch (const cv::Exception& e) {
    throw HardwareError(fmt::format("{}: reading the first frame failed: {}", m.where, e.what()));
  }
  const Clock::time_point first_stamp = Clock::now();
  if (!got) throw HardwareError(fmt::format("{}: opened but delivered no frame", m.where));
  if (first.cols != m.options.width_px || first.rows != m.options.height_px)
    throw HardwareError(fmt::format("{}: {}x{} configured, the source delivers {}x{}", m.where, m.options.width_px,
                                    m.options.height_px, first.cols, first.rows));
  if (first.type() != CV_8UC3)
    throw HardwareError(fmt::format("{}: delivers OpenCV type {}, 8-bit BGR (CV_8UC3) expected", m.where, first.type()));
  m.width_px = first.cols;
  m.height_px = first.rows;

  if (looks_like_path && std::filesystem::is_regular_file(source)) {
    const double fps = m.capture.get(cv::CAP_PROP_FPS);
    m.file_frame_period = to_duration(fps > 0 && fps <= 1000 ? 1.0 / fps : 1.0 / 30.0);
  }
  m.newest = first;
  m.newest_stamp = first_stamp;
  m.newest_seq = 1;
  m.reader = std::thread([&m] { m.read_loop(); });
  spdlog::info("{}: opened with {} at {}x{}", m.where, m.backend, m.width_px, m.height_px);
}

VideoCaptureCamera::~VideoCaptureCamera() {
  impl_->stop.store(true);
  // read() returns within a frame period on a live device; then the loop ends.
  if (impl_->reader.joinable()) impl_->reader.join();
  impl_->capture.release();
}

std::optional<Frame> VideoCaptureCamera::grab(double timeout_s) {
  Impl& m = *impl_;
  const auto deadline = Clock::now() + to_duration(std::max(0.0, timeout_s));
  for (;;) {
    cv::Mat image;
    Clock::time_point stamp;
    {
      std::unique_lock lock(m.mu);
      m.cv.wait_until(lock, deadline, [&] { return m.newest_seq > m.returned_seq || m.failed; });
      if (m.newest_seq > m.returned_seq) {
        // A frame read before a failure is still a good frame: hand it out first.
        image = m.newest;
        stamp = m.newest_stamp;
        m.returned_seq = m.newest_seq;
      } else if (m.failed) {
        throw HardwareError(m.failure);
      } else {
        return std::nullopt;
      }
    }
    const auto robot_time_s = m.clock(stamp - to_duration(m.options.capture_latency_s));
    if (!robot_time_s) {
      const auto n = ++m.dropped_without_time;
      if (!m.warned_without_time) {
        spdlog::warn("{}: dropping frames until the robot clock is known (arm state not received yet)", m.where);
        m.warned_without_time = true;
      }
      spdlog::debug("{}: {} frames dropped without robot time", m.where, n);
      continue;
    }
    Frame f;
    f.bgr = image;
    f.robot_time_s = *robot_time_s;
    f.index = m.next_index++;
    f.camera_name = m.options.name;
    return f;
  }
}

std::string VideoCaptureCamera::describe() const {
  return fmt::format("{} via {}, {}x{} px", impl_->where, impl_->backend, impl_->width_px, impl_->height_px);
}

int VideoCaptureCamera::width_px() const { return impl_->width_px; }
int VideoCaptureCamera::height_px() const { return impl_->height_px; }

std::uint64_t VideoCaptureCamera::frames_without_robot_time() const { return impl_->dropped_without_time.load(); }

VideoCaptureOptions videocapture_options_from_config(const CameraConfig& config) {
  VideoCaptureOptions o;
  o.source = config.device;
  o.width_px = config.width_px;
  o.height_px = config.height_px;
  o.exposure = config.exposure;
  o.gain = config.gain;
  o.name = "v4l2 " + config.device;
  return o;
}

}  // namespace softpick
