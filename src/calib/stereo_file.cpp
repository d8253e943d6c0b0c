// The stereo calibration file (OpenCV's stereo_calib layout, both cameras in one
// file): written by `softpick calibrate stereo`, read by the deformation monitor.
#include <fmt/format.h>

#include <cmath>
#include <opencv2/calib3d.hpp>

#include "calibration_files_detail.hpp"
#include "opencv_storage.hpp"
#include "softpick/calib/intrinsics_calibration.hpp"
#include "softpick/calib/stereo_calibration.hpp"
#include "softpick/core/atomic_file.hpp"
#include "softpick/core/errors.hpp"

namespace softpick {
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

StereoCalibrationFile read_document(const OpenCvDocument& doc) {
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

  StereoCalibrationFile out;
  out.path = doc.file();
  out.image_size = size;
  out.left = left;
  out.right = right;
  for (int r = 0; r < 3; ++r) {
    out.T_m(r) = t[static_cast<std::size_t>(r)];
    for (int c = 0; c < 3; ++c) out.R(r, c) = R.at<double>(r, c);
  }
  out.R1 = R1;
  out.R2 = R2;
  out.P1 = P1;
  out.P2 = P2;
  out.focal_px = f;
  out.baseline_m = B;
  return out;
}

}  // namespace

StereoCalibrationFile load_stereo_calibration(const std::filesystem::path& file) {
  const std::string text = calib_detail::read_calibration_text(file);
  // The document's readers check every value; this catch keeps an OpenCV exception
  // from escaping with no file or key in it.
  try {
    const OpenCvDocument doc(file, text);
    return read_document(doc);
  } catch (const CalibrationError&) {
    throw;
  } catch (const cv::Exception& e) {
    throw CalibrationError(file.string(), 0, "", fmt::format("OpenCV failed reading the stereo calibration: {}", e.what()));
  }
}

void save_stereo_calibration(const std::filesystem::path& file, const StereoCalibrationResult& s) {
  auto eigen_mat = [](const auto& m) {
    cv::Mat out(static_cast<int>(m.rows()), static_cast<int>(m.cols()), CV_64F);
    for (int r = 0; r < out.rows; ++r)
      for (int c = 0; c < out.cols; ++c) out.at<double>(r, c) = m(r, c);
    return out;
  };
  replace_file_atomically(file, [&](const std::filesystem::path& temp) {
    cv::FileStorage fsw(temp.string(), cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
    if (!fsw.isOpened()) throw Error(fmt::format("{}: cannot write", file.string()));
    fsw << "image_width" << s.left.image_width_px << "image_height" << s.left.image_height_px;
    fsw << "left_camera_matrix" << opencv_camera_matrix(s.left) << "left_distortion_coefficients"
        << opencv_distortion(s.left).reshape(1, 5);
    fsw << "right_camera_matrix" << opencv_camera_matrix(s.right) << "right_distortion_coefficients"
        << opencv_distortion(s.right).reshape(1, 5);
    fsw << "R" << eigen_mat(s.R) << "T" << eigen_mat(s.T_m) << "E" << eigen_mat(s.E) << "F" << eigen_mat(s.F);
    fsw << "rms_px" << s.rms_px << "mean_epipolar_error_px" << s.mean_epipolar_error_px;
    fsw << "R1" << s.R1 << "R2" << s.R2 << "P1" << s.P1 << "P2" << s.P2 << "Q" << s.Q;
    fsw.release();
    // A truncated file (disk full) must not replace a good one: read it back
    // before the rename, and compare the baseline.
    const StereoCalibrationFile back = load_stereo_calibration(temp);
    if (std::abs(back.baseline_m - s.baseline_m) > 1e-6 * std::max(1.0, s.baseline_m))
      throw Error(fmt::format("{}: written baseline {:.9g} m reads back as {:.9g} m", file.string(), s.baseline_m,
                              back.baseline_m));
  });
}

}  // namespace softpick
