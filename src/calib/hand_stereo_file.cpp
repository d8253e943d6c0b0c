// Hand-to-stereo calibration in OpenCV FileStorage YAML: T_gripper_rect (4×4,
// metres), method, and the disagreement of the paper's and the general solution.
#include <fmt/format.h>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "calib/calibration_files_detail.hpp"
#include "calib/opencv_storage.hpp"
#include "softpick/calib/calibration_files.hpp"
#include "softpick/core/atomic_file.hpp"
#include "softpick/core/errors.hpp"

namespace softpick {
namespace fs = std::filesystem;
namespace {

constexpr const char* kKey = "T_gripper_rect";

HandStereoCalibration read_hand_stereo(const fs::path& path, const std::string& text) {
  const calib_detail::OpenCvDocument doc(path, text);
  const std::string key =
      doc.require_key({kKey}, "the 4×4 rigid transform rectified left camera → gripper as an !!opencv-matrix [m]");
  const calib_detail::MatrixValues m = doc.read_matrix(key);
  if (m.rows != 4 || m.cols != 4)
    doc.fail(key, fmt::format("expected a 4×4 homogeneous transform, found {}×{}", m.rows, m.cols));
  const Eigen::Matrix4d T = Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(m.data.data());
  calib_detail::validate_hand_eye_matrix(T, doc.file(), doc.line(key), key);
  HandStereoCalibration c;
  c.T_gripper_rect.matrix() = T;
  c.method = doc.read_string(doc.require_key({"method"}, "the method (paper, pnp or nominal)"));
  if (c.method.empty()) doc.fail("method", "expected the name of the method, found ''");
  if (!doc.find_key({"disagreement_mm"}).empty()) c.disagreement_mm = doc.read_real("disagreement_mm");
  if (!doc.find_key({"disagreement_deg"}).empty()) c.disagreement_deg = doc.read_real("disagreement_deg");
  return c;
}

}  // namespace

HandStereoCalibration load_hand_stereo(const fs::path& path) {
  const std::string text = calib_detail::read_calibration_text(path);
  try {
    return read_hand_stereo(path, text);
  } catch (const cv::Exception& e) {
    throw CalibrationError(path.string(), 0, "", fmt::format("OpenCV cannot read the file: {}", e.what()));
  }
}

void save_hand_stereo(const fs::path& path, const HandStereoCalibration& c) {
  calib_detail::validate_hand_eye_matrix(c.T_gripper_rect.matrix(), path.string(), 0, kKey);
  if (c.method.empty()) throw CalibrationError(path.string(), 0, "method", "expected the name of the method, found ''");
  cv::Mat T(4, 4, CV_64F);
  for (int r = 0; r < 4; ++r)
    for (int col = 0; col < 4; ++col) T.at<double>(r, col) = c.T_gripper_rect.matrix()(r, col);
  try {
    replace_file_atomically(path, [&](const fs::path& temp) {
      cv::FileStorage out(temp.string(), cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
      if (!out.isOpened()) throw Error(fmt::format("cannot write '{}': OpenCV cannot create the file", temp.string()));
      out.writeComment(
          "softpick hand-to-stereo calibration. T_gripper_rect maps points of the rectified left camera to the "
          "gripper (flange) frame (p_gripper = T * p_rect), translation in metres.");
      out << kKey << T << "method" << c.method << "disagreement_mm" << c.disagreement_mm << "disagreement_deg"
          << c.disagreement_deg;
      out.release();
    }, [&](const fs::path& temp) {
      calib_detail::verify_written(temp, path, [&](const calib_detail::WrittenFile& f) {
        f.has_keys({kKey, "method", "disagreement_mm", "disagreement_deg"});
        const HandStereoCalibration read = read_hand_stereo(temp, f.text);
        for (int r = 0; r < 4; ++r)
          for (int col = 0; col < 4; ++col)
            f.same(kKey, c.T_gripper_rect.matrix()(r, col), read.T_gripper_rect.matrix()(r, col));
        f.same("method", c.method, read.method);
        f.same("disagreement_mm", c.disagreement_mm, read.disagreement_mm);
        f.same("disagreement_deg", c.disagreement_deg, read.disagreement_deg);
      });
    });
  } catch (const cv::Exception& e) {
    throw Error(fmt::format("cannot write '{}': {}", path.string(), e.what()));
  }
}

}  // namespace softpick
