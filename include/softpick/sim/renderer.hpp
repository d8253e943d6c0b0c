#pragma once
// The simulated eye-in-hand camera: renders what the TRUE camera on the flange
// sees at an instant, from the scene's true intrinsics, OpenCV distortion and
// hand–eye transform.
//
// How it stays fast (≤ 5 ms for 640×480 with 10 fruit on one core): the
// undistorted ray of every pixel is computed once per camera (a ray table); each
// frame a plane (belt, checkerboard) maps those rays to plane coordinates by one
// homography per pixel, the belt colour comes from a texture precomputed in belt
// coordinates (so it, and the leaves and stains baked into it, move with the belt),
// and each fruit is ray-cast as an ellipsoid only inside its projected bounding box.
//
// Image content: textured green belt with grey side rails and floor beyond it,
// distractors, the checkerboard (anti-aliased, so cv::findChessboardCorners and
// cornerSubPix find its corners at their true projections), shaded fruit with a
// specular highlight and a soft contact shadow, with the scene's hard light (when
// it has one) the fruit's terminator and their shadows cast on the belt along
// the light (exact per pixel on the belt plane; fruit cast no shadow on other
// fruit), the scene's lighting gain at t,
// motion blur along the belt's image direction of length speed × exposure (applied
// to the whole frame: the belt fills the view), and Gaussian sensor noise drawn
// from a table with a per-frame offset seeded by (seed, frame index).
#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core.hpp>
#include <span>
#include <vector>

#include "softpick/sim/scene.hpp"
#include "softpick/sim/world.hpp"
#include "softpick/vision/camera_model.hpp"

namespace softpick::sim {

/// Optional by-products of a render, for ground truth.
struct RenderTruth {
  /// CV_32SC1, image size: id of the fruit seen at each pixel centre, 0 = none.
  cv::Mat fruit_id;
};

class Renderer {
 public:
  /// Precomputes the ray table, belt texture (with distractors) and noise table.
  /// `seed` drives the texture, distractors and noise (pass the run's seed).
  /// Throws InputError for an invalid camera in the scene.
  Renderer(const Scene& scene, std::uint32_t seed);

  /// Frame seen from flange pose T_base_flange at t_s. The world should have been
  /// advanced to ≤ t_s; fruit are placed at t_s with World::fruit_position_at.
  /// frame_index seeds the sensor noise, so (seed, frame_index) → identical pixels.
  cv::Mat render(const World& world, const Eigen::Isometry3d& T_base_flange, double t_s,
                 std::uint64_t frame_index = 0, RenderTruth* truth = nullptr);
  /// As render(), into `out` (reallocated only when its size or type is wrong).
  void render_into(cv::Mat& out, const World& world, const Eigen::Isometry3d& T_base_flange, double t_s,
                   std::uint64_t frame_index = 0, RenderTruth* truth = nullptr);
  /// As render_into() from a copy of what the renderer needs of a World: its
  /// fruit and its time (World::fruits(), World::time_s()). Lets a caller copy
  /// those under its lock and render without holding it. Same pixels.
  void render_into(cv::Mat& out, std::span<const Fruit> fruits, double world_time_s,
                   const Eigen::Isometry3d& T_base_flange, double t_s, std::uint64_t frame_index = 0,
                   RenderTruth* truth = nullptr);

  const PinholeCamera& camera() const noexcept { return camera_; }
  const Eigen::Isometry3d& T_flange_camera() const noexcept { return T_flange_camera_; }
  int width_px() const noexcept { return width_; }
  int height_px() const noexcept { return height_; }

  /// True pixel of a base-frame point seen from T_base_flange; nullopt when the point
  /// is behind the camera. (May lie outside the image.)
  std::optional<Eigen::Vector2d> project(const Eigen::Isometry3d& T_base_flange,
                                         const Eigen::Vector3d& p_base_m) const;

  /// Image-space motion blur vector [px] for a belt point seen at the image centre
  /// from T_base_flange (speed × exposure along the belt). Zero for a static belt.
  Eigen::Vector2d blur_vector_px(const Eigen::Isometry3d& T_base_flange) const;

 private:
  void render_belt(cv::Mat& img, const Eigen::Isometry3d& T_base_camera, double travel_m);
  void render_checkerboard(cv::Mat& img, const Eigen::Isometry3d& T_base_camera);
  /// How a fruit is lit: shading ambient + direct·max(0, n·l) with l towards the
  /// key light, and how far (× the fruit's half-height, away from the light) its
  /// soft contact shadow is pushed. The defaults are the diffuse scenes' light.
  struct FruitLighting {
    Eigen::Vector3d to_light;
    float ambient = 0.30f, direct = 0.70f;
    double contact_shadow_shift = 0.35;
  };
  void render_fruit(cv::Mat& img, const Eigen::Isometry3d& T_base_camera, const Fruit& f,
                    const Eigen::Vector3d& centre_base_m, RenderTruth* truth, const FruitLighting& light);
  /// The hard light's shadows of every fruit on the belt plane, darkening the
  /// belt to `shadow_factor` of its lit brightness where any fruit blocks the light.
  void render_cast_shadows(cv::Mat& img, const Eigen::Isometry3d& T_base_camera, std::span<const Fruit> fruits,
                           const std::vector<Eigen::Vector3d>& centres_base_m, const Eigen::Vector3d& to_light,
                           double shadow_factor);
  bool pixel_box(const Eigen::Isometry3d& T_camera_base, const std::vector<Eigen::Vector3d>& corners_base,
                 cv::Rect& box) const;
  /// Pixel of a camera-frame point inside the field of view, else nullopt.
  std::optional<Eigen::Vector2d> project_from_camera(const Eigen::Vector3d& p_camera_m) const;
  void finish_frame(cv::Mat& img, double gain, std::uint64_t frame_index,
                    const Eigen::Vector2d& blur_px);

  Scene scene_;
  std::uint32_t seed_;
  PinholeCamera camera_;
  Eigen::Isometry3d T_flange_camera_;
  int width_ = 0, height_ = 0;
  double max_normalized_radius_ = 0;    ///< largest |(x, y)| of the ray table
  std::vector<float> rays_;             ///< (x, y) undistorted normalized coordinates per pixel
  cv::Mat belt_texture_;                ///< CV_8UC3; rows = across (w), cols = along (s), wraps along s
  double texel_m_ = 0.0005;
  int texture_cols_log2_ = 12;
  std::vector<std::uint8_t> noise_pos_;  ///< pre-drawn N(0, σ) samples, rounded: max(0, x)
  std::vector<std::uint8_t> noise_neg_;  ///< ... and max(0, −x)
  std::vector<float> scratch_;          ///< board coordinates of a bounding box
  cv::Mat blur_tmp_;
  std::vector<float> belt_row_s_, belt_row_w_, belt_row_l_;  ///< per-row scratch of render_belt
  /// Per-row scratch of render_fruit: premultiplied colour, coverage, and whether
  /// the ray hits the surface (1) or only the antialiased rim (0).
  std::vector<std::int32_t> shadow_row_;  ///< per-row darkening factors of a contact shadow (×256)
  cv::Mat cast_cover_;                  ///< CV_8U: how much of the hard light a belt pixel misses (0–255)
  std::vector<float> shadow_cover_row_; ///< per-row scratch of render_cast_shadows: coverage in [0, 1]
  std::vector<float> fruit_row_c0_, fruit_row_c1_, fruit_row_c2_, fruit_row_alpha_, fruit_row_hit_;
};

}  // namespace softpick::sim
