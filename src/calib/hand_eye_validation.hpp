#pragma once
// Cross-validation of hand–eye estimators: how well a result predicts views it
// did not see. Private to calib.
//
// The poses are split into K interleaved folds (pose i in fold i mod K). For each
// fold the estimator is fitted on the other folds (X and T_base_target), then
// every held-out view's corners are predicted through the kinematic chain from
// its reported flange pose alone, T_camera_target = (T_base_flange · X)⁻¹ ·
// T_base_target, and compared with the detected corners. That is exactly what
// the cell does with a calibration: it trusts X at flange poses it was not
// calibrated at. An estimator that fits the robot's pose error of its own views
// predicts new views worse, and this shows it.
#include <Eigen/Geometry>
#include <vector>

#include "hand_eye_refinement.hpp"
#include "softpick/calib/hand_eye_calibration.hpp"

namespace softpick::calib_detail {

struct HeldOutOptions {
  int folds = 8;  ///< K; min(K, number of views) is used
  double min_pair_rotation_deg = 5.0;
  double max_pair_rotation_deg = 175.0;
};

struct HeldOutError {
  double rms_px = -1;  ///< RMS corner prediction error over every held-out view
  int folds = 0;
  int failed_folds = 0;  ///< folds the estimator could not be fitted on (their views are not counted)
};

/// Held-out error of `method`'s closed form, and (when `refine_model`) of that
/// closed form refined on each fold with the model.
struct HeldOutComparison {
  HeldOutError closed_form;
  HeldOutError refined;
};

HeldOutComparison held_out_error(HandEyeMethod method, const HandEyeObservations& obs,
                                 const std::vector<Eigen::Isometry3d>& T_camera_target, const HeldOutOptions& options,
                                 const HandEyeErrorModel* refine_model);

}  // namespace softpick::calib_detail
