#include "softpick/monitor/stereo_geometry.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "softpick/calib/stereo_calibration.hpp"
#include "softpick/calib/intrinsics_calibration.hpp"
#include "softpick/core/errors.hpp"

namespace softpick::monitor {

Eigen::Vector3d RectifiedStereo::point_m(double u_px, double v_px, double disparity_px) const {
  const double d = disparity_px - cx_offset_px;
  if (!std::isfinite(d) || d <= 0) return Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  const double z = focal_px * baseline_m / d;
  return {(u_px - cx_px) * z / focal_px, (v_px - cy_px) * z / focal_px, z};
}

double RectifiedStereo::disparity_px(double z_m) const { return focal_px * baseline_m / z_m + cx_offset_px; }

void validate(const RectifiedStereo& s) {
  auto positive = [](const char* name, double v, const char* unit) {
    if (!std::isfinite(v) || !(v > 0))
      throw InputError(fmt::format("rectified stereo: {} must be a positive number [{}], got {}", name, unit, v));
  };
  positive("focal_px", s.focal_px, "px");
  positive("baseline_m", s.baseline_m, "m");
  if (s.image_size.width <= 0 || s.image_size.height <= 0)
    throw InputError(fmt::format("rectified stereo: image_size must be positive, got {}×{} px", s.image_size.width,
                                 s.image_size.height));
  auto finite = [](const char* name, double v) {
    if (!std::isfinite(v)) throw InputError(fmt::format("rectified stereo: {} must be finite, got {}", name, v));
  };
  finite("cx_px", s.cx_px);
  finite("cy_px", s.cy_px);
  finite("cx_offset_px", s.cx_offset_px);
}

void StereoRectifier::rectify(const cv::Mat& left, const cv::Mat& right, cv::Mat& left_rect,
                              cv::Mat& right_rect) const {
  const cv::Size want = rectifies() ? map_left_x.size() : geometry.image_size;
  auto check = [&](const cv::Mat& m, const char* side) {
    if (m.size() != want)
      throw InputError(fmt::format("{} image is {}×{} px but the stereo pair is calibrated for {}×{} px", side, m.cols,
                                   m.rows, want.width, want.height));
  };
  check(left, "left");
  check(right, "right");
  if (!rectifies()) {
    // Already rectified: share the caller's pixels rather than copy them.
    left_rect = left;
    right_rect = right;
    return;
  }
  cv::remap(left, left_rect, map_left_x, map_left_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  cv::remap(right, right_rect, map_right_x, map_right_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
}

StereoRectifier rectified_input(double focal_px, double baseline_m, cv::Size image_size, double cx_offset_px,
                                double cx_px, double cy_px) {
  StereoRectifier r;
  r.geometry.focal_px = focal_px;
  r.geometry.baseline_m = baseline_m;
  r.geometry.image_size = image_size;
  r.geometry.cx_offset_px = cx_offset_px;
  // Pixel centres run 0 … w−1, so the image's centre is (w − 1) / 2.
  r.geometry.cx_px = cx_px < 0 ? (image_size.width - 1) / 2.0 : cx_px;
  r.geometry.cy_px = cy_px < 0 ? (image_size.height - 1) / 2.0 : cy_px;
  validate(r.geometry);
  return r;
}

StereoRectifier load_stereo_rectifier(const std::filesystem::path& file) {
  const StereoCalibrationFile f = load_stereo_calibration(file);
  StereoRectifier out;
  out.geometry.focal_px = f.focal_px;
  out.geometry.baseline_m = f.baseline_m;
  out.geometry.cx_px = f.P1.at<double>(0, 2);
  out.geometry.cy_px = f.P1.at<double>(1, 2);
  out.geometry.cx_offset_px = f.P2.at<double>(0, 2) - f.P1.at<double>(0, 2);
  out.geometry.image_size = f.image_size;
  validate(out.geometry);
  Eigen::Matrix3d r1;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) r1(r, c) = f.R1.at<double>(r, c);
  out.T_rect_left.linear() = r1;
  try {
    // Fixed-point maps: cv::remap runs about twice as fast on them as on float maps.
    cv::initUndistortRectifyMap(opencv_camera_matrix(f.left), opencv_distortion(f.left), f.R1, f.P1, f.image_size,
                                CV_16SC2, out.map_left_x, out.map_left_y);
    cv::initUndistortRectifyMap(opencv_camera_matrix(f.right), opencv_distortion(f.right), f.R2, f.P2, f.image_size,
                                CV_16SC2, out.map_right_x, out.map_right_y);
  } catch (const cv::Exception& e) {
    throw CalibrationError(file.string(), 0, "P1", fmt::format("OpenCV cannot build the rectification maps: {}", e.what()));
  }
  return out;
}

}  // namespace softpick::monitor
