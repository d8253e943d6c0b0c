#pragma once
// Writes a recording session while the cell runs (`softpick run --record DIR`):
// PNG frames (lossless) and frames.csv with, per frame, the capture robot time,
// the flange pose at capture (UR pose vector), the belt encoder count when
// present and the camera name; plus copies of the config and calibration files.
//
// Writing happens on a background thread behind a bounded queue: submit() never
// blocks the loop. When the disk cannot keep up the queue is full and the frame
// is dropped and counted. frames.csv is appended and flushed per frame, so a
// crash loses at most the frame being written.
//
// frames.csv columns (header line first):
//   index,robot_time_s,x_m,y_m,z_m,rx_rad,ry_rad,rz_rad,encoder_count,camera,image
// (empty pose/encoder fields when unknown; numbers written with 17 significant
// digits so a replay is bit-identical). Images are frame_000000.png, … numbered
// in the order written; ',' and line breaks in camera names become '_'.
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "softpick/camera/camera.hpp"
#include "softpick/camera/png_writer.hpp"
#include "softpick/core/pose.hpp"

namespace softpick {

struct SessionRecorderOptions {
  std::size_t queue_frames = 64;  ///< frames waiting to be written before new ones are dropped
  /// Files copied into the session (config, intrinsics, hand–eye), under their names.
  std::vector<std::filesystem::path> copy_files;
  /// The config in force, copied as config.yaml so a replay finds it
  /// (RecordedCamera::session_config()); empty: none.
  std::filesystem::path config_file;
  /// How frames are written. Stored (the default) is the raw pixels in a PNG:
  /// 0.9 MB per 640×480 frame, written in ≈ 1.3 ms and replayed by dry-run at
  /// several hundred frames/s; compact halves the size and costs ≈ 5 ms per frame
  /// to decode (see png_writer.hpp).
  PngEncoding png = PngEncoding::Stored;
};

class SessionRecorder {
 public:
  /// Creates the folder (must not exist or be empty). Throws InputError.
  SessionRecorder(const std::filesystem::path& folder, SessionRecorderOptions options = {});
  /// Writes what is queued, then closes.
  ~SessionRecorder();
  SessionRecorder(const SessionRecorder&) = delete;
  SessionRecorder& operator=(const SessionRecorder&) = delete;

  /// Queues a frame (its pixels are shared, not copied: the caller must not
  /// write into frame.bgr afterwards). Never blocks; returns false when dropped.
  bool submit(const Frame& frame, const std::optional<UrPose>& flange_pose,
              std::optional<std::int64_t> encoder_count = std::nullopt);
  /// Waits until everything queued is on disk.
  void flush();
  std::size_t frames_written() const;
  std::size_t frames_dropped() const;
  /// The first write error, "" when none (writing stops at the first error).
  std::string error() const;
  const std::filesystem::path& folder() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace softpick
