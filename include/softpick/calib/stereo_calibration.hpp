#pragma once
// Stereo calibration of two cameras for the deformation monitor: intrinsics of each
// camera first (calibrate_intrinsics), then R, T, E, F by cv::stereoCalibrate,
// rectification (cv::stereoRectify) and its undistort–rectify maps.
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <filesystem>
#include <string>
#include <vector>

#include "softpick/calib/checkerboard.hpp"
#include "softpick/vision/camera_model.hpp"

namespace softpick {

/// One simultaneous capture with the board found in both images.
struct StereoView {
  std::string name;
  std::vector<cv::Point2f> left_px, right_px;  ///< spec.corner_count() each, OpenCV order
};

struct StereoOptions {
  /// false: intrinsics fixed (CALIB_FIX_INTRINSIC, the usual choice when each
  /// camera was calibrated alone); true: refined jointly from the given start.
  bool refine_intrinsics = false;
  /// 0: the rectified images keep only valid pixels; 1: keep all source pixels.
  double rectify_alpha = 0;
};

struct StereoCalibrationResult {
  CameraIntrinsics left, right;  ///< as used (refined when options.refine_intrinsics)
  /// p_right = R · p_left + T (OpenCV's convention), T in metres.
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d T_m = Eigen::Vector3d::Zero();
  Eigen::Matrix3d E = Eigen::Matrix3d::Zero();  ///< essential matrix (metres)
  Eigen::Matrix3d F = Eigen::Matrix3d::Zero();  ///< fundamental: x_rᵀ F x_l = 0 (undistorted px)
  double rms_px = -1;                           ///< stereoCalibrate's RMS reprojection error
  /// Mean distance of each undistorted right corner to the epipolar line F·x_l of
  /// its left corner, and of each left corner to Fᵀ·x_r (both directions averaged) [px].
  double mean_epipolar_error_px = -1;
  double baseline_m = 0;
  /// cv::stereoRectify outputs: rectifying rotations, projections, disparity→depth.
  cv::Mat R1, R2, P1, P2, Q;
  /// cv::initUndistortRectifyMap maps (CV_32FC1) for cv::remap of each image.
  cv::Mat map_left_x, map_left_y, map_right_x, map_right_y;
};

/// Throws InputError when there are fewer than 3 views, corner counts are wrong
/// (naming the view) or the two cameras' image sizes differ; GeometryError when
/// OpenCV fails. Intrinsics must carry their image size.
StereoCalibrationResult calibrate_stereo(const std::vector<StereoView>& views, const CheckerboardSpec& spec,
                                         const CameraIntrinsics& left, const CameraIntrinsics& right,
                                         const StereoOptions& options = {});

/// Mean symmetric epipolar distance [px] of matched distorted pixels under F
/// (points are undistorted with each camera's intrinsics first).
double mean_epipolar_error_px(const std::vector<cv::Point2f>& left_px, const std::vector<cv::Point2f>& right_px,
                              const CameraIntrinsics& left, const CameraIntrinsics& right, const Eigen::Matrix3d& F);

/// A stereo calibration file as `softpick calibrate stereo` writes it (OpenCV's
/// stereo_calib layout: image_width, image_height, left_/right_camera_matrix,
/// left_/right_distortion_coefficients, R, T, and the rectification R1, R2, P1, P2).
struct StereoCalibrationFile {
  std::filesystem::path path;
  cv::Size image_size;
  CameraIntrinsics left, right;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< p_right = R · p_left + T
  Eigen::Vector3d T_m = Eigen::Vector3d::Zero();
  /// The file's rectification, or cv::stereoRectify's (zero disparity, valid pixels
  /// only) when the file holds only the pair's geometry.
  cv::Mat R1, R2, P1, P2;
  double focal_px = 0;    ///< P1(0,0) = P2(0,0)
  double baseline_m = 0;  ///< −P2(0,3) / f
};

/// Throws CalibrationError naming the file and the key for anything missing or
/// malformed: a matrix's shape, R not a rotation, a baseline in millimetres, a
/// vertical or swapped pair, two focal lengths in P1 and P2.
StereoCalibrationFile load_stereo_calibration(const std::filesystem::path& file);

/// Writes `result` atomically, read back before it replaces `file`.
void save_stereo_calibration(const std::filesystem::path& file, const StereoCalibrationResult& result);

}  // namespace softpick
