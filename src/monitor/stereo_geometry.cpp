#include "softpick/monitor/stereo_geometry.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "calib/calibration_files_detail.hpp"
#include "calib/opencv_storage.hpp"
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

namespace {

using calib_detail::MatrixValues;
using calib_detail::OpenCvDocument;

cv::Mat to_mat(const MatrixValues& m) {
  cv::Mat out(m.rows, m.cols, CV_64F);
  for (int r = 0; r < m.rows; ++r)
    for (int c = 0; c < m.cols; ++c)
      out.at<double>(r, c) = m.data[static_cast<std::size_t>(r * m.cols + c)];
  return out;
}

cv::Mat read_shaped(const OpenCvDocument& doc, const std::string& key, int rows, int cols, const char* what) {
  const std::string k = doc.require_key({key.c_str()}, what);
  const MatrixValues m = doc.read_matrix(k);
  if (m.rows != rows || m.cols != cols)
    doc.fail(k, fmt::format("expected a {}×{} matrix, found {}×{}", rows, cols, m.rows, m.cols));
  return to_mat(m);
}

CameraIntrinsics read_camera(const OpenCvDocument& doc, const std::string& side, cv::Size size) {
  calib_detail::IntrinsicsKeys keys;
  keys.camera_matrix = doc.require_key({(side + "_camera_matrix").c_str()},
                                       "the 3×3 camera matrix of the " + side + " camera as an !!opencv-matrix");
  keys.distortion = doc.require_key({(side + "_distortion_coefficients").c_str()},
                                    "the " + side + " camera's distortion coefficients (k1 k2 p1 p2 k3)");
  keys.image_width_line = doc.line(keys.image_width);
  keys.image_height_line = doc.line(keys.image_height);
  keys.camera_matrix_line = doc.line(keys.camera_matrix);
  keys.distortion_line = doc.line(keys.distortion);
  CameraIntrinsics k;
  k.camera_name = side;
  k.image_width_px = size.width;
  k.image_height_px = size.height;
  const MatrixValues K = doc.read_matrix(keys.camera_matrix);
  if (K.rows != 3 || K.cols != 3)
    doc.fail(keys.camera_matrix, fmt::format("expected a 3×3 matrix, found {}×{}", K.rows, K.cols));
  calib_detail::take_camera_matrix(Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(K.data.data()), k,
                                   doc.file(), keys.camera_matrix_line, keys.camera_matrix);
  const std::vector<double> D = doc.read_real_list(keys.distortion);
  k.distortion = calib_detail::five_distortion_coefficients(D, {4, 5, 8, 12, 14}, doc.file(), keys.distortion_line,
                                                            keys.distortion);
  calib_detail::validate_intrinsics_at(k, doc.file(), keys);
  return k;
}

StereoRectifier load_from_document(const OpenCvDocument& doc) {
  const std::string wkey = doc.require_key({"image_width"}, "the image width [px] as an integer");
  const std::string hkey = doc.require_key({"image_height"}, "the image height [px] as an integer");
  const cv::Size size(doc.read_int(wkey), doc.read_int(hkey));
  if (size.width <= 0 || size.width > 65536) doc.fail(wkey, fmt::format("expected 1 to 65536 px, found {}", size.width));
  if (size.height <= 0 || size.height > 65536)
    doc.fail(hkey, fmt::format("expected 1 to 65536 px, found {}", size.height));
  const CameraIntrinsics left = read_camera(doc, "left", size);
  const CameraIntrinsics right = read_camera(doc, "right", size);
  const cv::Mat R = read_shaped(doc, "R", 3, 3, "the 3×3 rotation from the left to the right camera");
  std::string tkey = doc.require_key({"T"}, "the 3×1 translation from the left to the right camera [m]");
  const std::vector<double> t = doc.read_real_list(tkey);
  if (t.size() != 3) doc.fail(tkey, fmt::format("expected 3 values (a 3×1 matrix), found {}", t.size()));
  const cv::Mat T = (cv::Mat_<double>(3, 1) << t[0], t[1], t[2]);
  {
    Eigen::Matrix3d Re;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) Re(r, c) = R.at<double>(r, c);
    const double err = (Re.transpose() * Re - Eigen::Matrix3d::Identity()).norm();
    if (err > 1e-6 || Re.determinant() <= 0)
      doc.fail("R", fmt::format("expected a rotation (RᵀR = I, det +1), found |RᵀR − I| = {:.3g}, det {:.6g}", err,
                                Re.determinant()));
  }
  const double baseline = std::sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
  if (!(baseline > 1e-4) || baseline > 2.0)
    doc.fail(tkey, fmt::format("expected a baseline of 0.1 mm to 2 m, found {:.6g} m (millimetres written as metres?)",
                               baseline));

  const cv::Mat K1 = opencv_camera_matrix(left), D1 = opencv_distortion(left);
  const cv::Mat K2 = opencv_camera_matrix(right), D2 = opencv_distortion(right);
  cv::Mat R1, R2, P1, P2;
  // The rectification calibrate stereo wrote is used as it is; a file with only the
  // pair's geometry gets OpenCV's (zero-disparity principal points, valid pixels only).
  const bool has_rect = !doc.find_key({"R1"}).empty() || !doc.find_key({"P1"}).empty() ||
                        !doc.find_key({"R2"}).empty() || !doc.find_key({"P2"}).empty();
  if (has_rect) {
    R1 = read_shaped(doc, "R1", 3, 3, "the left rectifying rotation (cv::stereoRectify's R1)");
    R2 = read_shaped(doc, "R2", 3, 3, "the right rectifying rotation (cv::stereoRectify's R2)");
    P1 = read_shaped(doc, "P1", 3, 4, "the left rectified projection (cv::stereoRectify's P1)");
    P2 = read_shaped(doc, "P2", 3, 4, "the right rectified projection (cv::stereoRectify's P2)");
  } else {
    cv::Mat Q;
    try {
      cv::stereoRectify(K1, D1, K2, D2, size, R, T, R1, R2, P1, P2, Q, cv::CALIB_ZERO_DISPARITY, 0);
    } catch (const cv::Exception& e) {
      doc.fail("R", fmt::format("OpenCV cannot rectify this pair: {}", e.what()));
    }
  }
  const double f = P1.at<double>(0, 0);
  if (!(f > 0) || std::abs(P1.at<double>(1, 1) - f) > 1e-6 * f || std::abs(P2.at<double>(0, 0) - f) > 1e-6 * f)
    doc.fail("P1", fmt::format("expected one focal length in P1 and P2 (rectified images), found {}, {} and {}", f,
                               P1.at<double>(1, 1), P2.at<double>(0, 0)));
  if (std::abs(P2.at<double>(1, 3)) > 1e-6 * f)
    doc.fail("P2", fmt::format("the rectification is vertical (P2(1,3) = {:.6g}): the monitor needs the cameras side "
                               "by side, rows aligned",
                               P2.at<double>(1, 3)));
  const double B = -P2.at<double>(0, 3) / f;
  if (!(B > 0))
    doc.fail("P2", fmt::format("P2(0,3) = {:.6g} puts the right camera left of the left one: swap the two cameras",
                               P2.at<double>(0, 3)));

  StereoRectifier out;
  out.geometry.focal_px = f;
  out.geometry.baseline_m = B;
  out.geometry.cx_px = P1.at<double>(0, 2);
  out.geometry.cy_px = P1.at<double>(1, 2);
  out.geometry.cx_offset_px = P2.at<double>(0, 2) - P1.at<double>(0, 2);
  out.geometry.image_size = size;
  validate(out.geometry);
  Eigen::Matrix3d r1;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) r1(r, c) = R1.at<double>(r, c);
  out.T_rect_left.linear() = r1;
  try {
    // Fixed-point maps: cv::remap runs about twice as fast on them as on float maps.
    cv::initUndistortRectifyMap(K1, D1, R1, P1, size, CV_16SC2, out.map_left_x, out.map_left_y);
    cv::initUndistortRectifyMap(K2, D2, R2, P2, size, CV_16SC2, out.map_right_x, out.map_right_y);
  } catch (const cv::Exception& e) {
    doc.fail("P1", fmt::format("OpenCV cannot build the rectification maps: {}", e.what()));
  }
  return out;
}

}  // namespace

StereoRectifier load_stereo_rectifier(const std::filesystem::path& file) {
  const std::string text = calib_detail::read_calibration_text(file);
  // The document's readers check every value; this catch keeps an OpenCV exception
  // from escaping with no file or key in it.
  try {
    const OpenCvDocument doc(file, text);
    return load_from_document(doc);
  } catch (const CalibrationError&) {
    throw;
  } catch (const cv::Exception& e) {
    throw CalibrationError(file.string(), 0, "", fmt::format("OpenCV failed reading the stereo calibration: {}", e.what()));
  }
}

}  // namespace softpick::monitor
