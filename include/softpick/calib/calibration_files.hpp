#pragma once
// Calibration files.
//  Intrinsics: OpenCV FileStorage YAML (%YAML:1.0, !!opencv-matrix; what OpenCV's
//  calibrateCamera samples write: camera_matrix, distortion_coefficients,
//  image_width, image_height) or ROS camera_info YAML (camera_calibration_parsers
//  layout). The reader detects the format from the content.
//  Hand–eye: OpenCV FileStorage YAML with T_flange_camera (4×4), method, poses_used,
//  residual_mm, residual_deg.
// Every write is atomic; every load validates shapes, finiteness and plausibility
// and throws CalibrationError naming the file and the key.
#include <Eigen/Geometry>
#include <filesystem>
#include <string>
#include <vector>

#include "softpick/vision/camera_model.hpp"

namespace softpick {

enum class IntrinsicsFormat { opencv, ros };

/// Extra results of a calibration, written alongside the intrinsics when present.
struct IntrinsicsReport {
  double rms_px = -1;                 ///< < 0: unknown
  std::vector<double> per_view_errors_px;
  std::vector<std::string> dropped_views;
};

/// Reads intrinsics from an OpenCV FileStorage file (content starts with "%YAML:1.0",
/// holds "!!opencv-matrix" or is <opencv_storage> XML) or else a ROS camera_info
/// file. OpenCV files may use calibration.cpp's keys (camera_matrix,
/// distortion_coefficients, image_width, image_height, avg_reprojection_error,
/// per_view_reprojection_errors) or the old tutorial's (Camera_Matrix,
/// Distortion_Coefficients, image_Width, image_Height, Avg_Reprojection_Error);
/// other keys are ignored. 4, 5, 8, 12 or 14 OpenCV coefficients are accepted
/// when all after k3 are zero. `report`, when given, is reset and then filled
/// from the file (only on success). Validates like validate_intrinsics.
/// Throws CalibrationError (file, line when known, key, value found) for a missing,
/// unreadable, empty or malformed file; no OpenCV or yaml-cpp exception escapes.
CameraIntrinsics load_intrinsics(const std::filesystem::path& path, IntrinsicsReport* report = nullptr);

/// Writes intrinsics atomically (the old file stays if anything fails; missing
/// folders are created). OpenCV format is always YAML whatever the suffix, with keys
/// camera_name, image_width, image_height, camera_matrix, distortion_coefficients
/// (5×1), rms_px, per_view_errors, dropped_views. ROS format is the exact layout
/// camera_calibration_parsers writes (plumb_bob, R = I, P = [K | 0]) and has no
/// place for a report: a non-empty report throws CalibrationError.
/// Throws CalibrationError for intrinsics that fail validate_intrinsics or a report
/// with non-finite values (nothing is written), softpick::Error when writing fails.
void save_intrinsics(const std::filesystem::path& path, const CameraIntrinsics& intrinsics,
                     IntrinsicsFormat format = IntrinsicsFormat::opencv,
                     const IntrinsicsReport& report = {});

struct HandEyeCalibration {
  Eigen::Isometry3d T_flange_camera = Eigen::Isometry3d::Identity();
  std::string method = "tsai";
  bool refined = false;  ///< the closed-form result refined by reprojection
  int poses_used = 0;
  double residual_mm = -1;   ///< < 0: unknown
  double residual_deg = -1;  ///< < 0: unknown
};

/// Reads T_flange_camera (p_flange = T · p_camera, translation [m]), method and
/// poses_used (required) and residual_mm, residual_deg (optional, -1 when absent).
/// Throws CalibrationError unless T is 4×4, finite, with last row 0 0 0 1 (1e-9),
/// rotation orthonormal (‖RᵀR − I‖ < 1e-6) with det +1 and translation < 1 m.
HandEyeCalibration load_hand_eye(const std::filesystem::path& path);
/// Writes atomically after the same checks (CalibrationError, nothing written);
/// softpick::Error when writing fails.
void save_hand_eye(const std::filesystem::path& path, const HandEyeCalibration& calibration);

/// The hand-to-stereo calibration of the deformation monitor: where the rectified
/// left camera of the stereo pair sits in the gripper (= flange) frame.
struct HandStereoCalibration {
  Eigen::Isometry3d T_gripper_rect = Eigen::Isometry3d::Identity();  ///< p_gripper = T · p_rect [m]
  std::string method = "paper";  ///< "paper" (section III.A, Eqs. 1–8), "pnp" or "nominal"
  double disagreement_mm = -1;   ///< between the two solutions; < 0: unknown
  double disagreement_deg = -1;
};

/// Reads T_gripper_rect (4×4, the same checks as load_hand_eye) and method.
/// Throws CalibrationError naming the file and the key.
HandStereoCalibration load_hand_stereo(const std::filesystem::path& path);
/// Writes atomically after the same checks.
void save_hand_stereo(const std::filesystem::path& path, const HandStereoCalibration& calibration);

/// Checks plausibility (image sides 1..65536 px, finite focal lengths > 0, finite
/// skew, principal point inside the image: -0.5 ≤ cx ≤ width - 0.5 and likewise cy,
/// finite distortion) and throws CalibrationError with `file` as context.
void validate_intrinsics(const CameraIntrinsics& k, const std::string& file);

}  // namespace softpick
