#pragma once
// The whole monitor for one grasp: rectify → segment both images → masked
// disparity → mesh in the gripper frame → deformation against the reference
// captured at first contact. One object per grasp; not thread-safe (the feedback
// stage runs it on its own thread).
#include <optional>

#include <opencv2/core.hpp>

#include "softpick/monitor/deformation.hpp"
#include "softpick/monitor/masked_disparity.hpp"
#include "softpick/monitor/object_segmenter.hpp"
#include "softpick/monitor/stereo_geometry.hpp"
#include "softpick/monitor/surface_mesh.hpp"

namespace softpick::monitor {

struct MonitorOptions {
  SegmenterOptions segmentation;
  DisparityOptions disparity;
  MeshOptions mesh;
  /// T_gripper_rect: the rectified left camera in the gripper frame (from the
  /// hand-to-stereo calibration composed with the rectifier's T_rect_left).
  Eigen::Isometry3d T_gripper_rect = Eigen::Isometry3d::Identity();
};

struct MonitorFrame {
  cv::Mat left_rect, right_rect;  ///< rectified BGR
  cv::Mat left_mask, right_mask;  ///< object masks
  cv::Mat disparity;              ///< masked, +inf unknown, left image size
  SurfaceMesh mesh;
  std::optional<DeformationMeasures> measures;  ///< once a reference exists
};

class DeformationMonitor {
 public:
  /// `roi` is the object's region in the first (raw, left) frame; the colour model
  /// is learned there on the first process() call.
  DeformationMonitor(StereoRectifier rectifier, const cv::Rect& roi, MonitorOptions options = {});

  /// Processes one raw pair (rectified here when the rectifier has maps). The
  /// first frame, or the first after reset_reference(), whose mesh has a triangle
  /// becomes the reference surface (its measures compare it with itself: zero).
  /// `time_s` is recorded in the measures. The frame's images, masks and disparity
  /// are the monitor's buffers, reused for the next frame unless the caller still
  /// holds them (then fresh ones are made); already-rectified input is not copied.
  MonitorFrame process(const cv::Mat& left_bgr, const cv::Mat& right_bgr, double time_s = 0);

  /// The next frame becomes the reference (first contact).
  void reset_reference();
  bool has_reference() const noexcept { return reference_.has_value(); }
  const StereoRectifier& rectifier() const noexcept { return rectifier_; }

 private:
  StereoRectifier rectifier_;
  cv::Rect roi_;
  MonitorOptions options_;
  std::optional<ObjectSegmenter> segmenter_;
  cv::Rect left_hint_, right_hint_;
  std::optional<SurfaceMesh> reference_;
  int frame_ = 0;
  MaskedMatcher matcher_;
  cv::Mat left_rect_, right_rect_, left_mask_, right_mask_, disparity_;
};

}  // namespace softpick::monitor
