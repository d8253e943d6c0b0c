#pragma once
// Eye-in-hand calibration: T_flange_camera from N robot flange poses and images of
// a fixed checkerboard. Target pose per image by PnP with the calibrated
// intrinsics, then AX = XB on motion pairs (the method asked for, the others for
// comparison), views that disagree with the rest left out, every method's
// cross-validated prediction error, and on request a joint reprojection
// refinement with the robot's pose error in the model, kept only when it predicts
// held-out views better than the closed form.
//
// OpenCV 4.6 (Debian's) Tsai, Horaud and Daniilidis return wrong answers when a
// consecutive motion has a relative rotation near 0° or near 180° (opencv issue
// 24871, fixed upstream in 2024). softpick therefore never hands raw poses to
// cv::calibrateHandEye: Tsai–Lenz runs here in Eigen on all pose pairs whose relative
// rotation lies in [min_pair_rotation_deg, max_pair_rotation_deg], and the other
// methods get a walk through the poses whose every consecutive motion lies in
// [min_pair_rotation_deg, 110°] (see `safe_pose_order`; below 120° OpenCV 4.6's
// rotation→quaternion conversion keeps a consistent sign).
#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "softpick/calib/calibration_files.hpp"
#include "softpick/calib/checkerboard.hpp"
#include "softpick/vision/camera_model.hpp"

namespace softpick {

enum class HandEyeMethod { tsai, park, horaud, andreff, daniilidis };

/// "tsai", "park", "horaud", "andreff", "daniilidis".
std::string to_string(HandEyeMethod method);
/// Inverse of to_string; throws InputError listing the valid names.
HandEyeMethod parse_hand_eye_method(const std::string& name);

struct HandEyeView {
  std::string name;                     ///< image name, for the report
  Eigen::Isometry3d T_base_flange;      ///< from the robot (p_base = T · p_flange) [m]
  std::vector<cv::Point2f> corners_px;  ///< spec.corner_count() board corners
};

struct HandEyeOptions {
  /// The method whose result is the calibration (Tsai–Lenz, the design card's);
  /// the others are computed and reported alongside for comparison.
  HandEyeMethod method = HandEyeMethod::tsai;
  double min_pair_rotation_deg = 5.0;    ///< motion pairs rotating less carry no rotation information
  double max_pair_rotation_deg = 175.0;  ///< near 180° the rotation-axis parameterisations break down
  /// Try the joint reprojection refinement of the method's closed form (`--refine`).
  /// It is kept only when it predicts held-out views better than the closed form
  /// by min_held_out_gain; otherwise the closed form is kept and the result says why.
  bool refine = false;
  /// Fraction by which the refinement's held-out error must undercut the closed form's.
  double min_held_out_gain = 0.05;
  /// The arm's absolute pose accuracy per axis, the prior of the per-pose flange
  /// corrections in the refinement (UR5e: ±0.03 mm repeatable, millimetres absolute
  /// uncalibrated). ≤ 0: the refinement takes the robot's poses as exact.
  double robot_accuracy_mm = 0.5;
  double robot_accuracy_deg = 0.05;
  /// Drop views whose implied board pose disagrees with the others far beyond the
  /// rest (a pose recorded while moving, a misdetected board); named in the result.
  bool reject_outlier_views = true;
  /// Folds of the cross-validation (interleaved; fewer when there are fewer views).
  int validation_folds = 8;
  /// true: take the method whose closed form predicts held-out views best instead of `method`.
  bool choose_best_method = false;
};

struct HandEyeMethodResult {
  HandEyeMethod method = HandEyeMethod::tsai;
  bool ok = false;      ///< false: the method failed (error says why)
  std::string error;
  Eigen::Isometry3d T_flange_camera = Eigen::Isometry3d::Identity();
  double reprojection_rms_px = -1;  ///< over all corners of all views, T_base_target = mean implied
  double held_out_rms_px = -1;      ///< corner prediction error of views left out of the fit (cross-validation)
  /// Largest disagreement with any other successful method.
  double max_disagreement_mm = 0, max_disagreement_deg = 0;
};

/// ViSP-style consistency of one pose: the base→target transform it implies
/// (T_base_flange · X · T_camera_target) against the mean over all poses.
struct PoseConsistency {
  std::string name;
  double translation_mm = 0;
  double rotation_deg = 0;
  double reprojection_rms_px = 0;  ///< with the final X and T_base_target
  Eigen::Isometry3d T_camera_target = Eigen::Isometry3d::Identity();  ///< the board pose PnP found in the image
};

struct HandEyeQuality {
  std::vector<PoseConsistency> per_pose;  ///< the views used (outliers excluded)
  int motion_pairs_total = 0;    ///< pose pairs (i < j)
  int motion_pairs_used = 0;     ///< inside the rotation band
  int distinct_rotation_axes = 0;  ///< axes of the used motions ≥ 15° apart (sign ignored)
  double max_axis_angle_deg = 0;   ///< largest angle between two motion axes (sign ignored, ≤ 90°)
  double max_relative_rotation_deg = 0;  ///< largest rotation between two flange poses
  double corner_noise_px = 0;      ///< per-axis corner noise from the views' own PnP fits
};

/// A view left out because it disagrees with the others.
struct OutlierView {
  std::string name;
  double translation_mm = 0;  ///< its implied board pose's distance from the inliers' mean
  double rotation_deg = 0;
};

struct HandEyeResult {
  /// Final X: the method's closed form, or its refinement when that was kept;
  /// method = the method's name, refined = whether the refinement was kept;
  /// residual_mm / residual_deg = RMS per-pose consistency.
  HandEyeCalibration calibration;
  /// The method's closed-form result and its reprojection RMS.
  Eigen::Isometry3d closed_form_T_flange_camera = Eigen::Isometry3d::Identity();
  double closed_form_reprojection_rms_px = -1;
  /// When options.refine: what the refinement gave (kept or not) and its RMS.
  Eigen::Isometry3d refined_T_flange_camera = Eigen::Isometry3d::Identity();
  double refined_reprojection_rms_px = -1;
  /// Cross-validated corner prediction error of the closed form and (when tried) the refinement.
  double held_out_closed_form_px = -1;
  double held_out_refined_px = -1;
  bool refinement_tried = false;
  bool refinement_kept = false;
  std::string refinement_decision;  ///< one sentence: what was kept and why
  Eigen::Isometry3d T_base_target = Eigen::Isometry3d::Identity();
  HandEyeMethod winner = HandEyeMethod::tsai;
  std::vector<HandEyeMethodResult> methods;  ///< options.method first, then the others
  double reprojection_rms_px = -1;           ///< final, all corners of the views used
  std::vector<OutlierView> outliers;         ///< views left out
  HandEyeQuality quality;
  std::vector<std::string> warnings;
};

/// Full eye-in-hand calibration. Throws InputError for fewer than 3 views, a view
/// with the wrong corner count or a non-finite pose (naming the view), or invalid
/// intrinsics; GeometryError when fewer than 2 motion pairs fall inside the rotation
/// band, or every method fails.
HandEyeResult calibrate_hand_eye(const std::vector<HandEyeView>& views, const CameraIntrinsics& intrinsics,
                                 const CheckerboardSpec& spec, const HandEyeOptions& options = {});

/// Tsai–Lenz on explicit motion pairs A_k X = X B_k (A: flange motion
/// T_base_flange_i⁻¹ · T_base_flange_j, B: camera motion T_camera_target_i ·
/// T_camera_target_j⁻¹). Rotation from the modified Rodrigues vectors 2 sin(θ/2)·n
/// (taken with θ in [0, π], so no quaternion sign ambiguity) by least squares, then
/// translation by least squares. Throws GeometryError for fewer than 2 pairs or
/// sizes that differ.
Eigen::Isometry3d solve_tsai_lenz(const std::vector<Eigen::Isometry3d>& A, const std::vector<Eigen::Isometry3d>& B);

/// A sequence of pose indices in which every consecutive relative rotation lies in
/// [min_deg, max_deg]: a greedy walk over the admissible pose pairs, each pair used
/// at most once, poses revisited as needed (each step takes the unused pair with
/// the largest rotation; at most 3 motions per pose and 60 in all). cv::calibrateHandEye builds its motions from consecutive
/// poses only, so this is how it is fed without unsafe motions. Poses with no
/// admissible partner are left out.
std::vector<std::size_t> safe_pose_order(const std::vector<Eigen::Isometry3d>& T_base_flange, double min_deg,
                                         double max_deg);

}  // namespace softpick
