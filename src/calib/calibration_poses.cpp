// Suggested calibration poses: a deterministic pattern (golden-angle azimuths,
// cycling tilts, distances, rolls and image placements) with seeded jitter, so
// consecutive poses differ in every respect and any prefix of the list is
// already well spread.
#include "softpick/calib/calibration_poses.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>
#include <random>

#include "softpick/core/errors.hpp"
#include "softpick/core/pose.hpp"

namespace softpick {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

void validate(const CalibrationPoseOptions& o, const PinholeCamera& camera) {
  if (o.count < 1) throw InputError(fmt::format("calibration poses: count must be ≥ 1, got {}", o.count));
  if (!(o.min_distance_m > 0 && o.max_distance_m >= o.min_distance_m))
    throw InputError(fmt::format("calibration poses: distances must satisfy 0 < min ≤ max, got {} m and {} m",
                                 o.min_distance_m, o.max_distance_m));
  if (!(o.min_tilt_deg >= 0 && o.max_tilt_deg >= o.min_tilt_deg && o.max_tilt_deg < 80))
    throw InputError(fmt::format("calibration poses: tilts must satisfy 0 ≤ min ≤ max < 80°, got {}° and {}°",
                                 o.min_tilt_deg, o.max_tilt_deg));
  if (!(o.max_roll_deg >= 0 && o.max_roll_deg <= 90))
    throw InputError(fmt::format("calibration poses: max roll must lie in [0°, 90°], got {}°", o.max_roll_deg));
  if (!(o.max_image_offset >= 0 && o.max_image_offset <= 1))
    throw InputError(fmt::format("calibration poses: max image offset must lie in [0, 1], got {}", o.max_image_offset));
  if (!o.target_base_m.allFinite()) throw InputError("calibration poses: the target is not finite");
  if (camera.intrinsics().image_width_px <= 0 || camera.intrinsics().image_height_px <= 0)
    throw InputError("calibration poses: the camera guess has no image size");
}

// True when every point of the board's circle projects inside the image margin.
bool board_in_view(const Eigen::Isometry3d& T_base_camera, const PinholeCamera& camera, const Eigen::Vector3d& target,
                   double radius_m, double margin_px) {
  const Eigen::Isometry3d T_camera_base = T_base_camera.inverse();
  const double w = camera.intrinsics().image_width_px, h = camera.intrinsics().image_height_px;
  for (int k = 0; k < 24; ++k) {
    const double a = 2 * std::numbers::pi * k / 24;
    const Eigen::Vector3d p = T_camera_base * (target + radius_m * Eigen::Vector3d(std::cos(a), std::sin(a), 0));
    if (p.z() <= 0.05) return false;
    Eigen::Vector2d px;
    try {
      px = camera.project(p);
    } catch (const GeometryError&) {
      return false;
    }
    if (!(px.x() >= margin_px && px.x() <= w - 1 - margin_px && px.y() >= margin_px && px.y() <= h - 1 - margin_px))
      return false;
  }
  return true;
}

}  // namespace

std::vector<SuggestedPose> suggest_calibration_poses(const CalibrationPoseOptions& o, const PinholeCamera& camera,
                                                     const Eigen::Isometry3d& T_flange_camera_guess,
                                                     const CheckerboardSpec& board) {
  validate(o, camera);
  validate_checkerboard(board);
  const double radius_m =
      0.5e-3 * board.square_mm * std::hypot(static_cast<double>(board.cols + 1), static_cast<double>(board.rows + 1));
  const double w = camera.intrinsics().image_width_px, h = camera.intrinsics().image_height_px;
  // Image placements of the board centre, as fractions of the half image: the
  // corners and edge middles first (they carry the distortion), the centre last.
  static const double kPlaces[9][2] = {{-1, -1}, {1, 1}, {1, -1}, {-1, 1}, {0, -1}, {1, 0}, {0, 1}, {-1, 0}, {0, 0}};
  std::mt19937 rng(o.seed);
  std::uniform_real_distribution<double> jitter(-1.0, 1.0);

  std::vector<SuggestedPose> poses;
  const Eigen::Isometry3d X_inv = T_flange_camera_guess.inverse();
  for (int i = 0; i < o.count; ++i) {
    const double t_frac = (i % 3) / 2.0;  // tilt: min, middle, max, …
    const double d_frac = ((i / 3) % 3) / 2.0;
    const double tilt_deg = std::clamp(o.min_tilt_deg + t_frac * (o.max_tilt_deg - o.min_tilt_deg) + 2.0 * jitter(rng),
                                       o.min_tilt_deg, o.max_tilt_deg);
    const double distance_m =
        std::clamp(o.min_distance_m + d_frac * (o.max_distance_m - o.min_distance_m) + 0.01 * jitter(rng),
                   o.min_distance_m, o.max_distance_m);
    const double azimuth_rad = i * 137.50776 * kDeg + 5.0 * kDeg * jitter(rng);
    // Roll alternates sign and grows, so successive views also turn about the optical axis.
    const double roll_deg = std::clamp((i % 2 ? -1.0 : 1.0) * o.max_roll_deg * (0.35 + 0.65 * ((i / 2) % 3) / 2.0) +
                                           3.0 * jitter(rng),
                                       -o.max_roll_deg, o.max_roll_deg);

    const double tilt = tilt_deg * kDeg;
    const Eigen::Vector3d c = o.target_base_m + distance_m * Eigen::Vector3d(std::sin(tilt) * std::cos(azimuth_rad),
                                                                            std::sin(tilt) * std::sin(azimuth_rad),
                                                                            std::cos(tilt));
    const Eigen::Vector3d z = (o.target_base_m - c).normalized();
    // Image x along base +x (as at the look pose), then rolled.
    const Eigen::Vector3d x0 = (Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitX().dot(z) * z).normalized();
    Eigen::Matrix3d R0;
    R0.col(0) = x0;
    R0.col(1) = z.cross(x0);
    R0.col(2) = z;
    const Eigen::Matrix3d R_rolled = R0 * Eigen::AngleAxisd(roll_deg * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix();

    const auto& place = kPlaces[i % 9];
    double offset = o.max_image_offset;
    std::optional<Eigen::Isometry3d> T_base_camera;
    for (int attempt = 0; attempt < 12 && !T_base_camera; ++attempt, offset *= 0.8) {
      const Eigen::Vector2d pixel(0.5 * (w - 1) * (1 + offset * (place[0] + 0.1 * jitter(rng))),
                                  0.5 * (h - 1) * (1 + offset * (place[1] + 0.1 * jitter(rng))));
      const Eigen::Vector2d xy = camera.undistort_to_normalized(pixel);
      const Eigen::Vector3d n = Eigen::Vector3d(xy.x(), xy.y(), 1.0).normalized();
      // Turn the camera so the line of sight to the target comes in along n.
      const Eigen::Matrix3d Q = Eigen::Quaterniond::FromTwoVectors(n, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.linear() = R_rolled * Q;
      T.translation() = c;
      if (board_in_view(T, camera, o.target_base_m, radius_m, o.image_margin_px)) T_base_camera = T;
    }
    if (!T_base_camera) continue;
    const Eigen::Isometry3d T_base_flange = *T_base_camera * X_inv;
    bool inside = true;
    for (int k = 0; k < 3; ++k)
      inside = inside && T_base_flange.translation()[k] >= o.workspace_min_m[k] &&
               T_base_flange.translation()[k] <= o.workspace_max_m[k];
    if (!inside) continue;
    poses.push_back({*T_base_camera, T_base_flange, distance_m, tilt_deg, roll_deg});
  }
  return poses;
}

PoseDiversity pose_diversity(const std::vector<SuggestedPose>& poses) {
  PoseDiversity d;
  if (poses.empty()) return d;
  std::array<double, 3> lo{0, 0, 0}, hi{0, 0, 0};
  const Eigen::Matrix3d R_first = poses.front().T_base_camera.linear();
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const Eigen::Vector3d rv = rotation_vector_from_matrix(R_first.transpose() * poses[i].T_base_camera.linear());
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], rv[k]);
      hi[k] = std::max(hi[k], rv[k]);
    }
    for (std::size_t j = i + 1; j < poses.size(); ++j)
      d.max_relative_rotation_deg = std::max(
          d.max_relative_rotation_deg,
          rotation_angle_between_rad(poses[i].T_base_camera.linear(), poses[j].T_base_camera.linear()) / kDeg);
  }
  for (int k = 0; k < 3; ++k) d.axis_spread_deg[k] = (hi[k] - lo[k]) / kDeg;
  return d;
}

}  // namespace softpick
