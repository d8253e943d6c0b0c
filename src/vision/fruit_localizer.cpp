#include "softpick/vision/fruit_localizer.hpp"

namespace softpick {

FruitLocalizer::FruitLocalizer(PinholeCamera camera, const Eigen::Isometry3d& T_flange_camera, FixedHeightModel model)
    : camera_(std::move(camera)), T_flange_camera_(T_flange_camera), model_(model) {}

Eigen::Vector3d FruitLocalizer::locate(const Eigen::Vector2d& pixel, const Eigen::Isometry3d& T_base_flange) const {
  if (model_.mode == FixedHeightModel::Mode::literal) {
    const Eigen::Vector3d p_camera = back_project_literal(camera_.intrinsics().camera_matrix(), pixel, model_.literal_scale);
    return T_base_flange * T_flange_camera_ * p_camera;
  }
  return locate_at_height(pixel, T_base_flange, model_.plane_z_m());
}

Eigen::Vector3d FruitLocalizer::locate_at_height(const Eigen::Vector2d& pixel, const Eigen::Isometry3d& T_base_flange,
                                                 double plane_z_m) const {
  PlaneBackProjection options;
  options.min_ray_plane_cos = model_.min_ray_plane_cos;
  return back_project_to_plane(camera_, pixel, T_base_flange, T_flange_camera_, plane_z_m, options);
}

}  // namespace softpick
