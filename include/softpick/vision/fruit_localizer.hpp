#pragma once
// Turns a detected fruit's pixel into a point in the robot base frame, given the
// robot pose at the frame's capture instant. Wraps the two back-projection modes
// behind one call so detect, dry-run and run localise fruit identically.
#include <Eigen/Geometry>

#include "softpick/vision/back_projection.hpp"
#include "softpick/vision/camera_model.hpp"

namespace softpick {

struct FixedHeightModel {
  enum class Mode { plane, literal };
  Mode mode = Mode::plane;
  double belt_height_m = 0.0;          ///< belt/table surface, base-frame z [m]
  double fruit_half_height_m = 0.035;  ///< fruit centre above the belt [m]
  double literal_scale = 0.4;          ///< the paper's s, literal mode only
  double min_ray_plane_cos = 0.05;
  /// Plane mode: after a first estimate at the fixed height, put each fruit's
  /// centre at belt + height_ratio·(its measured diameter) and back-project
  /// again. The fixed height alone is off by (true − assumed height)·tan(ray
  /// angle): several mm for a small fruit near the image edge.
  bool height_from_diameter = false;
  double height_ratio = 0.48;  ///< centre height / diameter (a sphere: 0.5; fruit sag a little)
  double plane_z_m() const { return belt_height_m + fruit_half_height_m; }
};

class FruitLocalizer {
 public:
  FruitLocalizer(PinholeCamera camera, const Eigen::Isometry3d& T_flange_camera, FixedHeightModel model);

  /// Fruit centre in the base frame [m]. Plane mode: ray ∩ z = belt + half-height.
  /// Literal mode: K⁻¹[u v 1]·s in the camera frame, carried to the base frame.
  /// Throws GeometryError when the ray cannot meet the plane.
  Eigen::Vector3d locate(const Eigen::Vector2d& pixel, const Eigen::Isometry3d& T_base_flange) const;
  /// Plane mode at an explicit centre height z [m] (base frame). Throws GeometryError.
  Eigen::Vector3d locate_at_height(const Eigen::Vector2d& pixel, const Eigen::Isometry3d& T_base_flange,
                                   double plane_z_m) const;

  const PinholeCamera& camera() const noexcept { return camera_; }
  const Eigen::Isometry3d& T_flange_camera() const noexcept { return T_flange_camera_; }
  const FixedHeightModel& model() const noexcept { return model_; }

 private:
  PinholeCamera camera_;
  Eigen::Isometry3d T_flange_camera_;
  FixedHeightModel model_;
};

}  // namespace softpick
