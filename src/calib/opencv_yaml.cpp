// Intrinsics in OpenCV FileStorage YAML: what samples/cpp/calibration.cpp and the
// camera_calibration tutorial write (both key spellings), and what softpick writes.
#include <fmt/format.h>

#include <Eigen/Core>
#include <cmath>
#include <opencv2/core.hpp>

#include "calib/calibration_files_detail.hpp"
#include "calib/opencv_storage.hpp"
#include "softpick/core/atomic_file.hpp"
#include "softpick/core/errors.hpp"

namespace softpick::calib_detail {
namespace fs = std::filesystem;

CameraIntrinsics load_intrinsics_opencv(const fs::path& path, const std::string& text, IntrinsicsReport* report) {
  const OpenCvDocument doc(path, text);
  IntrinsicsKeys keys;
  keys.image_width = doc.require_key({"image_width", "image_Width"}, "the image width [px] as an integer");
  keys.image_height = doc.require_key({"image_height", "image_Height"}, "the image height [px] as an integer");
  keys.camera_matrix =
      doc.require_key({"camera_matrix", "Camera_Matrix"}, "the 3×3 camera matrix as an !!opencv-matrix");
  keys.distortion = doc.require_key({"distortion_coefficients", "Distortion_Coefficients"},
                                    "the distortion coefficients (k1 k2 p1 p2 k3) as an !!opencv-matrix");
  keys.image_width_line = doc.line(keys.image_width);
  keys.image_height_line = doc.line(keys.image_height);
  keys.camera_matrix_line = doc.line(keys.camera_matrix);
  keys.distortion_line = doc.line(keys.distortion);

  // The tutorial can calibrate a fisheye lens; its four coefficients belong to the
  // equidistant model and would be misread as k1 k2 p1 p2.
  if (const std::string fisheye = doc.find_key({"fisheye_model"}); !fisheye.empty() && doc.read_int(fisheye) != 0)
    doc.fail(fisheye, "this is a fisheye (equidistant) calibration; softpick's model is the pinhole camera with "
                      "k1 k2 p1 p2 k3");

  CameraIntrinsics k;
  if (const std::string name = doc.find_key({"camera_name"}); !name.empty()) k.camera_name = doc.read_string(name);
  k.image_width_px = doc.read_int(keys.image_width);
  k.image_height_px = doc.read_int(keys.image_height);

  const MatrixValues K = doc.read_matrix(keys.camera_matrix);
  if (K.rows != 3 || K.cols != 3)
    doc.fail(keys.camera_matrix, fmt::format("expected a 3×3 matrix, found {}×{}", K.rows, K.cols));
  take_camera_matrix(Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(K.data.data()), k, doc.file(),
                     keys.camera_matrix_line, keys.camera_matrix);

  const MatrixValues D = doc.read_matrix(keys.distortion);
  if (D.rows != 1 && D.cols != 1)
    doc.fail(keys.distortion, fmt::format("expected a 1×N or N×1 matrix, found {}×{}", D.rows, D.cols));
  // calibrateCamera returns 4, 5, 8, 12 or 14 coefficients depending on its flags.
  k.distortion = five_distortion_coefficients(D.data, {4, 5, 8, 12, 14}, doc.file(), keys.distortion_line,
                                              keys.distortion);
  validate_intrinsics_at(k, doc.file(), keys);

  IntrinsicsReport r;
  // OpenCV's avg_reprojection_error is sqrt(Σe²/N): the RMS softpick calls rms_px.
  if (const std::string key = doc.find_key({"rms_px", "avg_reprojection_error", "Avg_Reprojection_Error"});
      !key.empty())
    r.rms_px = doc.read_real(key);
  if (const std::string key =
          doc.find_key({"per_view_errors", "per_view_reprojection_errors", "Per_View_Reprojection_Errors"});
      !key.empty())
    r.per_view_errors_px = doc.read_real_list(key);
  if (const std::string key = doc.find_key({"dropped_views"}); !key.empty())
    r.dropped_views = doc.read_string_list(key);
  if (report != nullptr) *report = std::move(r);
  return k;
}

void save_intrinsics_opencv(const fs::path& path, const CameraIntrinsics& k, const IntrinsicsReport& report) {
  if (!std::isfinite(report.rms_px))
    throw CalibrationError(path.string(), 0, "rms_px", fmt::format("expected a finite RMS, found {}",
                                                                     number_text(report.rms_px)));
  for (double e : report.per_view_errors_px)
    if (!std::isfinite(e))
      throw CalibrationError(path.string(), 0, "per_view_errors",
                             fmt::format("expected finite errors, found {}", number_text(e)));

  const Eigen::Matrix3d Ke = camera_matrix_of(k);
  cv::Mat K(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) K.at<double>(r, c) = Ke(r, c);
  // 5×1, the shape calibrateCamera returns for the plumb-bob model.
  cv::Mat D(5, 1, CV_64F);
  for (int i = 0; i < 5; ++i) D.at<double>(i) = k.distortion[static_cast<std::size_t>(i)];

  replace_file_atomically(path, [&](const fs::path& temp) {
    // YAML whatever the suffix: the loader detects the format from the content.
    cv::FileStorage out(temp.string(), cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
    if (!out.isOpened()) throw Error(fmt::format("cannot write '{}': OpenCV cannot create the file", temp.string()));
    out.writeComment(
        "softpick camera intrinsics. Pixels as OpenCV: (0,0) is the centre of the top-left pixel; "
        "distortion k1 k2 p1 p2 k3; rms_px < 0 means unknown.");
    out << "camera_name" << k.camera_name;
    out << "image_width" << k.image_width_px;
    out << "image_height" << k.image_height_px;
    out << "camera_matrix" << K;
    out << "distortion_coefficients" << D;
    out << "rms_px" << report.rms_px;
    out << "per_view_errors" << report.per_view_errors_px;
    out << "dropped_views" << report.dropped_views;
    out.release();
  }, [&](const fs::path& temp) {
    verify_written(temp, path, [&](const WrittenFile& f) {
      f.has_keys({"camera_name", "image_width", "image_height", "camera_matrix", "distortion_coefficients",
                  "rms_px", "per_view_errors", "dropped_views"});
      IntrinsicsReport r;
      const CameraIntrinsics read = load_intrinsics_opencv(temp, f.text, &r);
      f.same("camera_name", k.camera_name, read.camera_name);
      f.same("image_width", k.image_width_px, read.image_width_px);
      f.same("image_height", k.image_height_px, read.image_height_px);
      const Eigen::Matrix3d K_read = camera_matrix_of(read);
      for (int row = 0; row < 3; ++row)
        for (int col = 0; col < 3; ++col) f.same("camera_matrix", Ke(row, col), K_read(row, col));
      for (std::size_t i = 0; i < 5; ++i) f.same("distortion_coefficients", k.distortion[i], read.distortion[i]);
      f.same("rms_px", report.rms_px, r.rms_px);
      f.same_count("per_view_errors", report.per_view_errors_px.size(), r.per_view_errors_px.size());
      for (std::size_t i = 0; i < r.per_view_errors_px.size(); ++i)
        f.same("per_view_errors", report.per_view_errors_px[i], r.per_view_errors_px[i]);
      f.same_count("dropped_views", report.dropped_views.size(), r.dropped_views.size());
      for (std::size_t i = 0; i < r.dropped_views.size(); ++i)
        f.same("dropped_views", report.dropped_views[i], r.dropped_views[i]);
    });
  });
}

}  // namespace softpick::calib_detail
