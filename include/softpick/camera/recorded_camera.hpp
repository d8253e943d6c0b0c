#pragma once
// Recorded frames as a Camera, for dry-run and replay:
//   - a session folder written by SessionRecorder (frames.csv next to PNGs):
//     each frame comes with its robot time and the flange pose at capture;
//   - a plain folder of images (natural file-name order, frame2 before frame10; no poses);
//   - a video file (anything OpenCV's VideoCapture opens; no poses).
// grab() returns frames in order and std::nullopt at the end.
// Frame times and indices per kind:
//   - session: index and robot_time_s as recorded (bit-identical);
//   - images:  index = position in the ordered file list (a skipped file leaves
//              a gap), robot_time_s = index / 10.0 — a made-up 10 fps clock, as
//              plain images carry no time;
//   - video:   index = frame number from 0, robot_time_s = the frame's position
//              in the video (CAP_PROP_POS_MSEC / 1000). A frame that
// cannot be read (unreadable, truncated, wrong size) is skipped and reported
// through bad_frames(); it never stops the replay.
#include <Eigen/Geometry>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "softpick/camera/camera.hpp"
#include "softpick/core/pose.hpp"

namespace softpick {

/// What a recording stores per frame besides the image.
struct FrameRecord {
  std::uint64_t index = 0;
  double robot_time_s = 0;
  std::optional<UrPose> flange_pose;        ///< at capture [m, rad]
  std::optional<std::int64_t> encoder_count;
  std::string camera_name;
  std::string image_file;                   ///< relative to the session folder
};

struct BadFrame {
  std::string name;    ///< file name (or "video frame N")
  std::string reason;  ///< "cannot be decoded", "640x480 expected, got 320x240", "empty file"
};

class RecordedCamera final : public Camera {
 public:
  /// Opens a session folder, an image folder or a video file. Throws InputError
  /// (missing, empty, malformed frames.csv naming the line) .
  /// expected size 0×0: taken from the first readable frame.
  explicit RecordedCamera(const std::filesystem::path& source, int expected_width_px = 0, int expected_height_px = 0);
  ~RecordedCamera() override;

  /// The next frame, std::nullopt at the end (timeout unused).
  std::optional<Frame> grab(double timeout_s) override;
  std::string describe() const override;
  int width_px() const override;
  int height_px() const override;

  /// Kind of source: "session", "images" or "video".
  const std::string& kind() const noexcept;
  /// Per frame metadata of the frame last returned by grab() (session: poses; others: index only).
  const FrameRecord& last_record() const;
  const std::vector<BadFrame>& bad_frames() const noexcept;
  /// Number of frames in the source (video: as reported by OpenCV, may be 0 when unknown).
  std::size_t frame_count() const noexcept;
  /// The session's copy of the config in force ("" for other kinds).
  std::filesystem::path session_config() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace softpick
