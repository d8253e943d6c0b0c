#pragma once
// The reprojection refinement of a hand–eye result, with the robot's pose error
// in the model. Private to calib.
//
// Every corner of every view is predicted through the kinematic chain,
//   p_camera = (T_base_flange_i · Δ_i · X)⁻¹ · T_base_target · p_target,
// and the refinement adjusts X = T_flange_camera, T_base_target and, per view, a
// small flange correction Δ_i (the arm's absolute pose error at that stop). Δ_i
// has a Gaussian prior of the arm's stated accuracy, so one pose the arm reported
// a few millimetres wrong is absorbed by its own Δ_i instead of pulling X, while X
// is still what every view agrees on. Pixel residuals are scaled by the corner
// noise measured by each view's own PnP fit. Both terms use a Huber loss (3σ), so
// a gross error costs linearly, not quadratically.
//
// Solved by Levenberg–Marquardt on the normal equations with the per-view blocks
// eliminated (Schur complement): 12 global unknowns, 6 per view, numerical
// derivatives per view, so 100 views cost milliseconds per iteration.
#include <Eigen/Geometry>
#include <vector>

#include "softpick/vision/camera_model.hpp"

namespace softpick::calib_detail {

/// What the refinement sees: per view the flange pose, the board points and the corners.
struct HandEyeObservations {
  std::vector<Eigen::Isometry3d> T_base_flange;
  std::vector<Eigen::Vector3d> object_m;  ///< the board, the same in every view
  std::vector<std::vector<Eigen::Vector2d>> corners_px;
  const PinholeCamera* camera = nullptr;

  std::size_t size() const noexcept { return T_base_flange.size(); }
  /// Observations of the views `indices`, in that order.
  HandEyeObservations subset(const std::vector<std::size_t>& indices) const;
};

/// The error model. sigma_flange_* ≤ 0 turns the flange corrections off (the
/// classic refinement, which takes the robot's poses as exact).
struct HandEyeErrorModel {
  double sigma_px = 0.3;                 ///< corner noise [px]
  double sigma_flange_m = 0.5e-3;        ///< arm's absolute position error per pose, per axis [m]
  double sigma_flange_rad = 0.05 * 3.14159265358979323846 / 180.0;  ///< and rotation, per axis [rad]
};

struct HandEyeRefinement {
  Eigen::Isometry3d T_flange_camera = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_base_target = Eigen::Isometry3d::Identity();
  /// Per view Δ_i: the flange's pose at that stop is T_base_flange_i · Δ_i (identity without the model).
  std::vector<Eigen::Isometry3d> flange_correction;
  int iterations = 0;
};

HandEyeRefinement refine_hand_eye(const HandEyeObservations& obs, const Eigen::Isometry3d& X0,
                                  const Eigen::Isometry3d& T_base_target0, const HandEyeErrorModel& model);

/// Corner residuals (projected − observed) of view i at X and T_base_target with
/// the reported flange pose corrected by `correction` [px]; a point behind the
/// camera gives 1000 px.
std::vector<Eigen::Vector2d> view_residuals_px(const HandEyeObservations& obs, std::size_t i,
                                               const Eigen::Isometry3d& X, const Eigen::Isometry3d& T_base_target,
                                               const Eigen::Isometry3d& correction = Eigen::Isometry3d::Identity());

/// RMS corner residual over the views (per corner, both axes) [px].
double reprojection_rms_px(const HandEyeObservations& obs, const Eigen::Isometry3d& X,
                           const Eigen::Isometry3d& T_base_target);

/// Per view RMS corner residual [px].
std::vector<double> per_view_reprojection_rms_px(const HandEyeObservations& obs, const Eigen::Isometry3d& X,
                                                 const Eigen::Isometry3d& T_base_target);

}  // namespace softpick::calib_detail
