// Hand–eye calibration in OpenCV FileStorage YAML: T_flange_camera (4×4, metres),
// method, poses_used, residual_mm, residual_deg.
#include <fmt/format.h>

#include <Eigen/Core>
#include <cmath>
#include <opencv2/core.hpp>

#include "calib/calibration_files_detail.hpp"
#include "calib/opencv_storage.hpp"
#include "softpick/calib/calibration_files.hpp"
#include "softpick/core/atomic_file.hpp"
#include "softpick/core/errors.hpp"

namespace softpick {
namespace fs = std::filesystem;
namespace {

constexpr const char* kTransformKey = "T_flange_camera";

void validate_hand_eye_values(const HandEyeCalibration& c, const std::string& file) {
  calib_detail::validate_hand_eye_matrix(c.T_flange_camera.matrix(), file, 0, kTransformKey);
  if (c.method.empty()) throw CalibrationError(file, 0, "method", "expected the name of the method, found ''");
  if (c.poses_used < 0)
    throw CalibrationError(file, 0, "poses_used", fmt::format("expected a count >= 0, found {}", c.poses_used));
  if (!std::isfinite(c.residual_mm))
    throw CalibrationError(file, 0, "residual_mm",
                           fmt::format("expected a finite residual, found {}", calib_detail::number_text(c.residual_mm)));
  if (!std::isfinite(c.residual_deg))
    throw CalibrationError(file, 0, "residual_deg", fmt::format("expected a finite residual, found {}",
                                                                calib_detail::number_text(c.residual_deg)));
}

HandEyeCalibration read_hand_eye(const fs::path& path, const std::string& text) {
  const calib_detail::OpenCvDocument doc(path, text);
  const std::string key =
      doc.require_key({kTransformKey}, "the 4×4 rigid transform camera → flange as an !!opencv-matrix [m]");
  const calib_detail::MatrixValues m = doc.read_matrix(key);
  if (m.rows != 4 || m.cols != 4)
    doc.fail(key, fmt::format("expected a 4×4 homogeneous transform, found {}×{}", m.rows, m.cols));
  const Eigen::Matrix4d T = Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(m.data.data());
  calib_detail::validate_hand_eye_matrix(T, doc.file(), doc.line(key), key);

  HandEyeCalibration c;
  c.T_flange_camera.matrix() = T;
  c.method = doc.read_string(doc.require_key({"method"}, "the name of the hand-eye method (tsai, park, nominal…)"));
  if (c.method.empty()) doc.fail("method", "expected the name of the method, found ''");
  // Files written before `refined` had its own key say so in the method's name.
  constexpr std::string_view kLegacySuffix = "+refined";
  if (c.method.size() > kLegacySuffix.size() && c.method.ends_with(kLegacySuffix)) {
    c.method.resize(c.method.size() - kLegacySuffix.size());
    c.refined = true;
  }
  if (!doc.find_key({"refined"}).empty()) {
    const int refined = doc.read_int("refined");
    if (refined != 0 && refined != 1) doc.fail("refined", fmt::format("expected 0 or 1, found {}", refined));
    c.refined = refined == 1;
  }
  c.poses_used = doc.read_int(doc.require_key({"poses_used"}, "the number of poses used (an integer >= 0)"));
  if (c.poses_used < 0) doc.fail("poses_used", fmt::format("expected a count >= 0, found {}", c.poses_used));
  // Residuals are optional: a hand-measured (nominal) transform has none.
  if (!doc.find_key({"residual_mm"}).empty()) c.residual_mm = doc.read_real("residual_mm");
  if (!doc.find_key({"residual_deg"}).empty()) c.residual_deg = doc.read_real("residual_deg");
  return c;
}

}  // namespace

HandEyeCalibration load_hand_eye(const fs::path& path) {
  const std::string text = calib_detail::read_calibration_text(path);
  try {
    return read_hand_eye(path, text);
  } catch (const cv::Exception& e) {
    throw CalibrationError(path.string(), 0, "", fmt::format("OpenCV cannot read the file: {}", e.what()));
  }
}

void save_hand_eye(const fs::path& path, const HandEyeCalibration& calibration) {
  validate_hand_eye_values(calibration, path.string());
  const Eigen::Matrix4d Te = calibration.T_flange_camera.matrix();
  cv::Mat T(4, 4, CV_64F);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) T.at<double>(r, c) = Te(r, c);
  try {
    replace_file_atomically(path, [&](const fs::path& temp) {
      cv::FileStorage out(temp.string(), cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
      if (!out.isOpened())
        throw Error(fmt::format("cannot write '{}': OpenCV cannot create the file", temp.string()));
      out.writeComment(
          "softpick hand-eye calibration. T_flange_camera maps camera-frame points to the flange frame "
          "(p_flange = T * p_camera), translation in metres; residuals < 0 mean unknown.");
      out << kTransformKey << T;
      out << "method" << calibration.method;
      out << "refined" << (calibration.refined ? 1 : 0);
      out << "poses_used" << calibration.poses_used;
      out << "residual_mm" << calibration.residual_mm;
      out << "residual_deg" << calibration.residual_deg;
      out.release();
    }, [&](const fs::path& temp) {
      calib_detail::verify_written(temp, path, [&](const calib_detail::WrittenFile& f) {
        f.has_keys({kTransformKey, "method", "refined", "poses_used", "residual_mm", "residual_deg"});
        const HandEyeCalibration read = read_hand_eye(temp, f.text);
        for (int r = 0; r < 4; ++r)
          for (int c = 0; c < 4; ++c) f.same(kTransformKey, Te(r, c), read.T_flange_camera.matrix()(r, c));
        f.same("method", calibration.method, read.method);
        f.same("refined", calibration.refined ? 1.0 : 0.0, read.refined ? 1.0 : 0.0);
        f.same("poses_used", calibration.poses_used, read.poses_used);
        f.same("residual_mm", calibration.residual_mm, read.residual_mm);
        f.same("residual_deg", calibration.residual_deg, read.residual_deg);
      });
    });
  } catch (const cv::Exception& e) {
    throw Error(fmt::format("cannot write '{}': {}", path.string(), e.what()));
  }
}

}  // namespace softpick
