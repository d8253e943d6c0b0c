#pragma once
// The stereo pair as the monitor uses it: a rectified pair (row-aligned images,
// one focal length, a baseline), either made from a calibrated pair
// (calibrate stereo's file → undistort–rectify maps) or given directly the way
// public stereo data sets publish already-rectified images
// (`--rectified --focal-px F --baseline-m B [--cx-offset-px D]`).
//
// Rectified left camera frame R: x right, y down, z forward (OpenCV's). A pixel
// (u, v) of the left rectified image with disparity d = u_left − u_right > 0 is
//   Z = f·B / (d − cx_offset),  X = (u − cx)·Z / f,  Y = (v − cy)·Z / f,
// with cx_offset = cx_right − cx_left (0 for most data sets).
#include <Eigen/Geometry>
#include <filesystem>
#include <opencv2/core.hpp>

namespace softpick::monitor {

struct RectifiedStereo {
  double focal_px = 0;       ///< f of both rectified images [px], > 0
  double baseline_m = 0;     ///< distance between the optical centres [m], > 0
  double cx_px = 0, cy_px = 0;  ///< principal point of the left rectified image [px]
  double cx_offset_px = 0;   ///< cx_right − cx_left [px]
  cv::Size image_size;       ///< of the rectified images [px]

  /// 3-D point in the rectified left camera frame [m] of pixel (u, v) with
  /// disparity d [px]; NaN point when d − cx_offset ≤ 0 or d is not finite.
  Eigen::Vector3d point_m(double u_px, double v_px, double disparity_px) const;
  /// Disparity [px] that a point at depth z_m [m] has.
  double disparity_px(double z_m) const;
};

/// Throws InputError naming the value when f, B or the size are not finite and > 0.
void validate(const RectifiedStereo& s);

/// A calibrated pair: rectification maps and the rectified geometry.
struct StereoRectifier {
  RectifiedStereo geometry;
  /// T_rectified_left: from the unrectified left camera frame to the rectified one
  /// (R1 of cv::stereoRectify); identity for already-rectified input.
  Eigen::Isometry3d T_rect_left = Eigen::Isometry3d::Identity();
  /// cv::remap's maps of each camera; empty: input already rectified. From
  /// load_stereo_rectifier they are the fixed-point pair (map_*_x CV_16SC2, map_*_y
  /// CV_16UC1 interpolation table), which remaps about twice as fast as float maps;
  /// float maps (CV_32FC1 each) work as well.
  cv::Mat map_left_x, map_left_y, map_right_x, map_right_y;

  bool rectifies() const noexcept { return !map_left_x.empty(); }
  /// Remaps a raw pair; already-rectified input is shared, not copied (the outputs
  /// are the inputs' headers). Throws InputError when an image's size is not the
  /// calibrated one.
  void rectify(const cv::Mat& left, const cv::Mat& right, cv::Mat& left_rect, cv::Mat& right_rect) const;
};

/// From a stereo calibration file written by `softpick calibrate stereo`
/// (OpenCV YAML: image_width, image_height, left_/right_camera_matrix,
/// left_/right_distortion_coefficients, R, T, and the rectification R1, R2, P1, P2;
/// without those four the pair is rectified here as calibrate stereo does). The
/// geometry comes from P1 and P2 (f, cx, cy; B = −P2(0,3)/f; cx_offset =
/// P2(0,2) − P1(0,2)), T_rect_left from R1. Throws CalibrationError naming the file
/// and the key for anything missing or malformed (a matrix's shape, R not a
/// rotation, a baseline in millimetres, a vertical or swapped pair).
StereoRectifier load_stereo_rectifier(const std::filesystem::path& file);

/// Already-rectified input (public data sets): no maps. Validates.
StereoRectifier rectified_input(double focal_px, double baseline_m, cv::Size image_size, double cx_offset_px = 0,
                                double cx_px = -1, double cy_px = -1);  ///< cx/cy < 0: the image centre

}  // namespace softpick::monitor
