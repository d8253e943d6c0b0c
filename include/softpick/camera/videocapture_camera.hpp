#pragma once
// A real camera through OpenCV's VideoCapture: a V4L2 device ("/dev/video0" or
// "0"), a GStreamer pipeline string (contains '!') or a network stream URL
// ("rtsp://…", "http://…"). Resolution, exposure and gain come from the config.
//
// VideoCapture delivers frames from a driver queue: a frame read late is old.
// A background thread therefore reads continuously and keeps only the newest
// frame, stamped with the PC steady-clock instant it was read (minus the
// configured capture latency), which the clock mapping turns into robot time.
// grab() returns only frames newer than the one it returned last. A read
// failure is final: frames read before it are still returned, then grab() throws.
// A video file as source plays at its own frame rate, like a live camera (for
// dry runs and tests; RecordedCamera replays a file frame by frame instead).
#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "softpick/camera/camera.hpp"
#include "softpick/config/cell_config.hpp"

namespace softpick {

/// PC steady-clock instant → robot time [s]; std::nullopt when not known yet
/// (the frame is then dropped: without its robot time it cannot be localised).
using RobotClock = std::function<std::optional<double>(std::chrono::steady_clock::time_point)>;

struct VideoCaptureOptions {
  std::string source;            ///< device path/index, pipeline or URL
  int width_px = 640;
  int height_px = 480;
  double exposure = -1;          ///< < 0: automatic
  double gain = -1;              ///< < 0: camera default
  double capture_latency_s = 0;  ///< exposure-to-read delay subtracted from the stamp [s]
  std::string name = "camera";
};

class VideoCaptureCamera final : public Camera {
 public:
  /// Opens the source and checks the first frame's size against width/height.
  /// Throws HardwareError naming the source (cannot open, wrong size, no frame).
  VideoCaptureCamera(VideoCaptureOptions options, RobotClock clock);
  ~VideoCaptureCamera() override;
  std::optional<Frame> grab(double timeout_s) override;
  std::string describe() const override;
  int width_px() const override;
  int height_px() const override;
  /// Frames dropped because the robot clock did not know their instant yet.
  std::uint64_t frames_without_robot_time() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

VideoCaptureOptions videocapture_options_from_config(const CameraConfig& config);

}  // namespace softpick
