#pragma once
// The stereo camera role of the deformation monitor: two cameras on the gripper
// that watch the fruit in the fingers. One interface for every source — two live
// cameras (V4L2, network streams), a recorded pair of folders, one image pair,
// and the simulated cell's stereo rig — so the monitor learns what it knows only
// through it.
#include <memory>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "softpick/camera/camera.hpp"

namespace softpick {

struct StereoFrame {
  cv::Mat left_bgr, right_bgr;  ///< CV_8UC3, the same size
  double robot_time_s = 0;      ///< capture instant (the later of the two) [s]
  std::uint64_t index = 0;
};

class StereoCamera {
 public:
  virtual ~StereoCamera() = default;
  /// The next pair; std::nullopt when none arrived within timeout_s (or a
  /// recording ended). Throws HardwareError when a camera failed.
  virtual std::optional<StereoFrame> grab(double timeout_s) = 0;
  virtual std::string describe() const = 0;
};

/// Two cameras as a pair: each grab takes the next frame of both and reports
/// the later capture time. A pair whose two captures lie more than
/// max_skew_s apart is dropped (the fruit moves between them) and the next one
/// taken, within the timeout.
class PairedCameras final : public StereoCamera {
 public:
  PairedCameras(std::unique_ptr<Camera> left, std::unique_ptr<Camera> right, double max_skew_s = 0.02);
  std::optional<StereoFrame> grab(double timeout_s) override;
  std::string describe() const override;

 private:
  std::unique_ptr<Camera> left_, right_;
  double max_skew_s_;
  std::uint64_t index_ = 0;
};

/// A recorded or single pair: `left` and `right` are two image files (one pair,
/// returned once) or two folders of images (paired in natural file-name order;
/// their counts must match). Throws InputError naming the path when missing,
/// empty, unreadable, mismatched in count or size.
std::unique_ptr<StereoCamera> open_recorded_stereo(const std::string& left, const std::string& right);

}  // namespace softpick
