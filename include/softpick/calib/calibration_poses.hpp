#pragma once
// Suggested camera poses for calibrating an eye-in-hand camera against a board
// lying roughly flat at a known point of the base frame.
//
// Each pose looks at the board from 0.30–0.40 m, tilted 10°–30° away from the
// vertical in a different azimuth, rolled about the optical axis and aimed so the
// board lands at a different part of the image. Intrinsics then see the board
// across the image, at several sizes and tilts (ROS camera_calibration's
// x / y / size / skew coverage), and hand–eye gets motions whose rotation axes
// point in every direction, which AX = XB needs to determine X.
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "softpick/calib/checkerboard.hpp"
#include "softpick/vision/camera_model.hpp"

namespace softpick {

struct CalibrationPoseOptions {
  Eigen::Vector3d target_base_m{0.0, -0.40, 0.0};  ///< approximate board centre (base frame) [m]
  int count = 15;                  ///< poses wanted (≥ 1)
  double min_distance_m = 0.30, max_distance_m = 0.40;  ///< camera → target
  double min_tilt_deg = 10, max_tilt_deg = 30;  ///< line of sight vs the board normal (base +z)
  double max_roll_deg = 35;        ///< rotation about the optical axis, ± this
  /// How far off the image centre the board centre is aimed, as a fraction of the
  /// half image; pulled back towards the centre until the whole board (in any
  /// in-plane orientation: a circle of its half diagonal) stays in view.
  double max_image_offset = 0.8;
  double image_margin_px = 12;     ///< the board keeps this far from the image border
  /// Flange positions must lie in this box (the arm's workspace) [m].
  std::array<double, 3> workspace_min_m{-1e9, -1e9, -1e9};
  std::array<double, 3> workspace_max_m{1e9, 1e9, 1e9};
  std::uint32_t seed = 1;          ///< jitter of the pattern (same seed → same poses)
};

struct SuggestedPose {
  Eigen::Isometry3d T_base_camera = Eigen::Isometry3d::Identity();  ///< p_base = T · p_camera
  Eigen::Isometry3d T_base_flange = Eigen::Isometry3d::Identity();  ///< to command (with the guess X)
  double distance_m = 0, tilt_deg = 0, roll_deg = 0;
};

/// Poses for a camera described by `camera` (a guess is enough: the nominal
/// calibration) mounted at T_flange_camera_guess (p_flange = T · p_camera), looking
/// at `board` centred near options.target_base_m. A candidate whose board would
/// leave the image is pulled towards the image centre; one whose flange lies
/// outside the workspace box is skipped, so fewer than options.count may come
/// back. The camera's image x axis stays within ±90° of base +x, so consecutive
/// poses never need a half turn of the wrist. Throws InputError for bad options
/// (count < 1, distances or tilts not increasing and positive, a camera without
/// an image size).
std::vector<SuggestedPose> suggest_calibration_poses(const CalibrationPoseOptions& options,
                                                     const PinholeCamera& camera,
                                                     const Eigen::Isometry3d& T_flange_camera_guess,
                                                     const CheckerboardSpec& board);

/// Largest rotation between any two of the camera orientations [deg] and the
/// largest spread (max − min) of the rotation-vector component about each camera
/// axis relative to the first pose [deg]: how well the set determines a hand–eye.
struct PoseDiversity {
  double max_relative_rotation_deg = 0;
  std::array<double, 3> axis_spread_deg{0, 0, 0};
};
PoseDiversity pose_diversity(const std::vector<SuggestedPose>& poses);

}  // namespace softpick
