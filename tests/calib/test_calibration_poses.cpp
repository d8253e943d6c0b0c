// Suggested calibration poses: geometry of each pose against its definition, the
// board in view, the workspace box honoured, and — the point of the exercise —
// a hand–eye solved from ideal corners at those poses comes back exact.
#include "softpick/calib/calibration_poses.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "softpick/calib/hand_eye_calibration.hpp"
#include "softpick/core/errors.hpp"
#include "softpick/core/pose.hpp"

namespace softpick {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

CameraIntrinsics nominal() {
  CameraIntrinsics k;
  k.image_width_px = 640;
  k.image_height_px = 480;
  k.fx_px = k.fy_px = 610;
  k.cx_px = 320;
  k.cy_px = 240;
  k.distortion = {-0.12, 0.05, 0, 0, 0};
  return k;
}

Eigen::Isometry3d nominal_x() {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(0.06, 0.0, 0.045);
  return X;
}

// The board centred on the target, its x along base x, facing up.
Eigen::Isometry3d board_at(const Eigen::Vector3d& centre, const CheckerboardSpec& spec, double yaw_rad = 0) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = centre - T.linear() * Eigen::Vector3d((spec.cols - 1) * spec.square_mm * 5e-4,
                                                          (spec.rows - 1) * spec.square_mm * 5e-4, 0);
  return T;
}

TEST(CalibrationPoses, EachPoseLooksAtTheTargetFromTheRequestedDistanceAndTilt) {
  const CalibrationPoseOptions o;
  const CheckerboardSpec spec;
  const PinholeCamera camera(nominal());
  const auto poses = suggest_calibration_poses(o, camera, nominal_x(), spec);
  ASSERT_EQ(poses.size(), 15u);
  for (const auto& p : poses) {
    const Eigen::Vector3d to_camera = p.T_base_camera.translation() - o.target_base_m;
    EXPECT_NEAR(to_camera.norm(), p.distance_m, 1e-9);
    EXPECT_GE(p.distance_m, 0.30 - 1e-12);
    EXPECT_LE(p.distance_m, 0.40 + 1e-12);
    const double tilt_deg = std::acos(to_camera.normalized().z()) / kDeg;
    EXPECT_NEAR(tilt_deg, p.tilt_deg, 1e-6);
    EXPECT_GE(tilt_deg, 10 - 1e-9);
    EXPECT_LE(tilt_deg, 30 + 1e-9);
    // The flange pose is the camera pose through the guess X.
    EXPECT_TRUE((p.T_base_flange * nominal_x()).isApprox(p.T_base_camera, 1e-12));
    // The target is in front of the camera and the whole board (any yaw) projects inside the image.
    for (double yaw : {0.0, 0.7, 1.6, 2.5}) {
      const auto px = project_checkerboard(spec, camera, p.T_base_camera.inverse() * board_at(o.target_base_m, spec, yaw));
      for (const auto& q : px) {
        EXPECT_GT(q.x, 0);
        EXPECT_LT(q.x, 639);
        EXPECT_GT(q.y, 0);
        EXPECT_LT(q.y, 479);
      }
    }
    // Image x stays within ±90° of base +x: no half turns of the wrist between poses.
    EXPECT_GT(p.T_base_camera.linear().col(0).x(), 0);
  }
}

TEST(CalibrationPoses, SameSeedSamePosesOtherSeedOtherPoses) {
  CalibrationPoseOptions o;
  const PinholeCamera camera(nominal());
  const auto a = suggest_calibration_poses(o, camera, nominal_x(), {});
  const auto b = suggest_calibration_poses(o, camera, nominal_x(), {});
  o.seed = 2;
  const auto c = suggest_calibration_poses(o, camera, nominal_x(), {});
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_TRUE(a[i].T_base_flange.isApprox(b[i].T_base_flange, 0));
  EXPECT_FALSE(a[0].T_base_flange.isApprox(c[0].T_base_flange, 1e-6));
}

TEST(CalibrationPoses, RotationsAreDiverseAboutEveryAxis) {
  const auto poses = suggest_calibration_poses({}, PinholeCamera(nominal()), nominal_x(), {});
  const PoseDiversity d = pose_diversity(poses);
  EXPECT_GE(d.max_relative_rotation_deg, 40.0);
  for (int k = 0; k < 3; ++k) EXPECT_GE(d.axis_spread_deg[k], 25.0) << "camera axis " << k;
}

TEST(CalibrationPoses, IdealCornersAtThePosesDetermineTheHandEye) {
  // The true camera differs from the guess used for planning, as on the cell.
  CameraIntrinsics truth = nominal();
  truth.fx_px = 618.4;
  truth.fy_px = 616.9;
  truth.cx_px = 324.7;
  truth.cy_px = 236.2;
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = matrix_from_rotation_vector(Eigen::Vector3d(0.006, -0.009, 0.004));
  X.translation() = Eigen::Vector3d(0.0612, -0.0018, 0.0463);
  const CheckerboardSpec spec;
  const CalibrationPoseOptions o;
  const Eigen::Isometry3d T_base_board = board_at(o.target_base_m + Eigen::Vector3d(0.004, -0.006, 0.002), spec, 0.05);
  const auto poses = suggest_calibration_poses(o, PinholeCamera(nominal()), nominal_x(), spec);
  std::vector<HandEyeView> views;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    // The arm goes where it was told; the camera really sits at X on the flange.
    const Eigen::Isometry3d T_camera_board = (poses[i].T_base_flange * X).inverse() * T_base_board;
    views.push_back({"v" + std::to_string(i), poses[i].T_base_flange,
                     project_checkerboard(spec, PinholeCamera(truth), T_camera_board)});
  }
  const HandEyeResult r = calibrate_hand_eye(views, truth, spec);
  EXPECT_GE(r.quality.distinct_rotation_axes, 3);
  EXPECT_LT((r.calibration.T_flange_camera.translation() - X.translation()).norm(), 1e-6);
  EXPECT_LT(rotation_angle_between_rad(r.calibration.T_flange_camera.linear(), X.linear()), 1e-6);
}

TEST(CalibrationPoses, FlangesOutsideTheWorkspaceAreSkipped) {
  CalibrationPoseOptions o;
  o.workspace_min_m = {-1, -1, -1};
  o.workspace_max_m = {0.02, 1, 1};  // cuts off the poses looking from +x
  const auto poses = suggest_calibration_poses(o, PinholeCamera(nominal()), nominal_x(), {});
  EXPECT_LT(poses.size(), 15u);
  EXPECT_GE(poses.size(), 3u);
  for (const auto& p : poses) EXPECT_LE(p.T_base_flange.translation().x(), 0.02);
}

TEST(CalibrationPoses, BadOptionsAreInputErrors) {
  const PinholeCamera camera(nominal());
  CalibrationPoseOptions o;
  o.count = 0;
  EXPECT_THROW(suggest_calibration_poses(o, camera, nominal_x(), {}), InputError);
  o = {};
  o.min_distance_m = 0.5;
  o.max_distance_m = 0.3;
  EXPECT_THROW(suggest_calibration_poses(o, camera, nominal_x(), {}), InputError);
  o = {};
  o.max_tilt_deg = 85;
  EXPECT_THROW(suggest_calibration_poses(o, camera, nominal_x(), {}), InputError);
  CameraIntrinsics no_size = nominal();
  no_size.image_width_px = 0;
  no_size.image_height_px = 0;
  EXPECT_THROW(suggest_calibration_poses({}, PinholeCamera(no_size), nominal_x(), {}), InputError);
}

}  // namespace
}  // namespace softpick
