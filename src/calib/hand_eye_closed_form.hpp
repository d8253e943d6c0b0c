#pragma once
// The closed-form hand–eye solvers on given board poses: the motion pairs, Tsai–Lenz
// in Eigen, the other methods through cv::calibrateHandEye on a safe pose chain.
// Private to calib; calibrate_hand_eye and its cross-validation call it on the
// whole pose set and on folds of it.
#include <Eigen/Geometry>
#include <vector>

#include "softpick/calib/hand_eye_calibration.hpp"

namespace softpick::calib_detail {

/// The elements of `v` at `idx`, in that order (a fold, the views kept).
template <typename T>
std::vector<T> pick(const std::vector<T>& v, const std::vector<std::size_t>& idx) {
  std::vector<T> out;
  out.reserve(idx.size());
  for (std::size_t i : idx) out.push_back(v[i]);
  return out;
}

/// AX = XB motion pairs (i < j) whose relative flange rotation lies in the band.
struct MotionPairs {
  std::vector<Eigen::Isometry3d> A;  ///< flange motions T_base_flange_i⁻¹ · T_base_flange_j
  std::vector<Eigen::Isometry3d> B;  ///< camera motions T_camera_target_i · T_camera_target_j⁻¹
  std::vector<Eigen::Vector3d> axes;  ///< rotation axis of each A
  int total = 0;                      ///< all pairs i < j
  double max_relative_rotation_deg = 0;
};

MotionPairs motion_pairs(const std::vector<Eigen::Isometry3d>& T_base_flange,
                         const std::vector<Eigen::Isometry3d>& T_camera_target, double min_deg, double max_deg);

/// X = T_flange_camera by `method` from the poses. Tsai–Lenz on all pairs in the
/// band; the others via OpenCV on `safe_pose_order`. Throws GeometryError (fewer
/// than 2 pairs, no chain of 3 poses, a non-finite result) or cv::Exception.
Eigen::Isometry3d closed_form_hand_eye(HandEyeMethod method, const std::vector<Eigen::Isometry3d>& T_base_flange,
                                       const std::vector<Eigen::Isometry3d>& T_camera_target,
                                       double min_pair_rotation_deg, double max_pair_rotation_deg);

/// Chordal mean rotation and mean translation.
Eigen::Isometry3d mean_pose(const std::vector<Eigen::Isometry3d>& poses);

/// T_base_target implied by each view: T_base_flange_i · X · T_camera_target_i.
std::vector<Eigen::Isometry3d> implied_targets(const std::vector<Eigen::Isometry3d>& T_base_flange,
                                               const Eigen::Isometry3d& X,
                                               const std::vector<Eigen::Isometry3d>& T_camera_target);

}  // namespace softpick::calib_detail
