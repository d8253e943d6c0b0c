#pragma once
// Loader for tests/data/tabb_rwhe_dataset1: a real eye-in-hand data set (88 stops
// of a real arm, the chessboard poses the authors estimated from the real images,
// their intrinsics and their published hand–eye answer). See its README.md.
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "softpick/calib/checkerboard.hpp"
#include "softpick/calib/hand_eye_calibration.hpp"
#include "softpick/vision/camera_model.hpp"

namespace softpick::test {

struct TabbDataset {
  CameraIntrinsics intrinsics;            ///< as published (640×480)
  CheckerboardSpec board;                 ///< 7×5 inner corners, 28.5 mm
  std::vector<std::string> names;         ///< image0 … image87
  std::vector<Eigen::Isometry3d> T_base_flange;    ///< B_i⁻¹, metres
  std::vector<Eigen::Isometry3d> T_camera_target;  ///< A_i, metres
  Eigen::Isometry3d published_T_flange_camera;     ///< Z⁻¹, metres
};

/// Reads the data set from the source tree; throws std::runtime_error naming the
/// file and line of anything malformed.
TabbDataset load_tabb_dataset();

/// Hand–eye views of poses `indices` (all when empty): the flange pose, and as
/// corners the board's inner corners projected through the published intrinsics at
/// the published board pose (the data set carries the poses the authors measured
/// from the real images, not the images).
std::vector<HandEyeView> tabb_views(const TabbDataset& data, const std::vector<std::size_t>& indices = {});

}  // namespace softpick::test
