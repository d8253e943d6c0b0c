// Eye-in-hand calibration on synthetic data: a fixed board in the base frame, a
// known T_flange_camera, flange poses chosen so the camera sees the board, corners
// projected through a known camera with seeded 0.2 px noise.
#include "softpick/calib/hand_eye_calibration.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <fstream>
#include <random>

#include "softpick/core/errors.hpp"
#include "softpick/core/pose.hpp"
#include "support/temp_dir.hpp"

namespace softpick {
namespace {
using ::testing::HasSubstr;

constexpr double kDeg = 3.14159265358979323846 / 180.0;

CameraIntrinsics camera_intrinsics() {
  CameraIntrinsics k;
  k.image_width_px = 640;
  k.image_height_px = 480;
  k.fx_px = 610;
  k.fy_px = 612;
  k.cx_px = 318;
  k.cy_px = 242;
  k.distortion = {-0.1, 0.04, 0.0005, -0.0003, 0};
  return k;
}

Eigen::Isometry3d true_flange_camera() {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = matrix_from_rotation_vector(Eigen::Vector3d(0.05, -0.08, 1.52));
  X.translation() = Eigen::Vector3d(0.032, -0.061, 0.045);
  return X;
}

Eigen::Isometry3d true_base_target() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = matrix_from_rotation_vector(Eigen::Vector3d(3.1, 0.05, 0.0));  // board facing up
  T.translation() = Eigen::Vector3d(0.45, -0.12, 0.02);
  return T;
}

// Camera pose looking at the board centre from `distance_m`, tilted by
// (tilt_x, tilt_y) and rolled by `roll` about the optical axis [deg].
Eigen::Isometry3d camera_target(double distance_m, double tilt_x, double tilt_y, double roll, double du, double dv) {
  const CheckerboardSpec spec;
  const Eigen::Vector3d centre((spec.cols - 1) * spec.square_mm * 5e-4, (spec.rows - 1) * spec.square_mm * 5e-4, 0);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(tilt_x * kDeg, Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(tilt_y * kDeg, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(roll * kDeg, Eigen::Vector3d::UnitZ()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(du, dv, distance_m) - T.linear() * centre;
  return T;
}

struct PoseSpec {
  double distance_m, tilt_x, tilt_y, roll, du, dv;
};

// A camera mounted sideways: its optical axis along the flange's −x. OpenCV 4.6's
// quaternion conversion then picks opposite signs for the flange and camera
// motions of a near-180° roll about the optical axis.
Eigen::Isometry3d sideways_flange_camera() {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = (Eigen::AngleAxisd(-90 * kDeg, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(20 * kDeg, Eigen::Vector3d::UnitZ()))
                   .toRotationMatrix();
  X.translation() = Eigen::Vector3d(-0.055, 0.012, 0.07);
  return X;
}

std::vector<HandEyeView> make_views(const std::vector<PoseSpec>& specs, double noise_px, unsigned seed,
                                    const Eigen::Isometry3d& X_true = true_flange_camera()) {
  const PinholeCamera camera(camera_intrinsics());
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0, noise_px);
  std::vector<HandEyeView> views;
  for (const auto& s : specs) {
    const Eigen::Isometry3d T_ct = camera_target(s.distance_m, s.tilt_x, s.tilt_y, s.roll, s.du, s.dv);
    HandEyeView v;
    v.name = "pose_" + std::to_string(views.size());
    v.T_base_flange = true_base_target() * T_ct.inverse() * X_true.inverse();
    v.corners_px = project_checkerboard({}, camera, T_ct);
    for (auto& p : v.corners_px) {
      p.x += static_cast<float>(noise(rng));
      p.y += static_cast<float>(noise(rng));
    }
    views.push_back(std::move(v));
  }
  return views;
}

std::vector<PoseSpec> random_specs(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(-1, 1);
  std::vector<PoseSpec> specs;
  for (int i = 0; i < n; ++i)
    specs.push_back({0.22 + 0.06 * U(rng), 30 * U(rng), 30 * U(rng), 60 * U(rng), 0.02 * U(rng), 0.015 * U(rng)});
  return specs;
}

double translation_error_mm(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return 1e3 * (a.translation() - b.translation()).norm();
}
double rotation_error_deg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return rotation_angle_between_rad(a.linear(), b.linear()) / kDeg;
}

// The arm's reported flange poses with its absolute error: each axis off by up to
// ±translation_mm and the rotation by up to ±rotation_deg about each axis
// (uniform); views `bad` get a gross error instead (a pose recorded while moving).
struct RobotError {
  double translation_mm = 0, rotation_deg = 0;
  std::vector<std::size_t> bad;
  double bad_mm = 5.0, bad_deg = 1.0;
};
void perturb_flange_poses(std::vector<HandEyeView>& views, const RobotError& e, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(-1, 1);
  for (std::size_t i = 0; i < views.size(); ++i) {
    const bool bad = std::find(e.bad.begin(), e.bad.end(), i) != e.bad.end();
    const double t_mm = bad ? e.bad_mm / std::sqrt(3.0) : e.translation_mm;
    const double r_deg = bad ? e.bad_deg / std::sqrt(3.0) : e.rotation_deg;
    Eigen::Isometry3d D = Eigen::Isometry3d::Identity();
    const Eigen::Vector3d sign(U(rng), U(rng), U(rng));
    D.translation() = 1e-3 * t_mm * (bad ? sign.cwiseSign() : sign);
    const Eigen::Vector3d rsign(U(rng), U(rng), U(rng));
    D.linear() = matrix_from_rotation_vector(r_deg * kDeg * (bad ? rsign.cwiseSign() : rsign));
    views[i].T_base_flange = views[i].T_base_flange * D;
  }
}

// Issue 17's case: an arm with its real absolute error (±0.5 mm, ±0.05° per pose)
// and two views whose pose was recorded wrong (5 mm, 1°). The two are found and
// left out; the refinement does not predict held-out views better than the closed
// form here, so it is rejected, and the result is within 1 mm and 0.2°. Five seeds.
TEST(HandEyeSelection, NoisyArmAndBadViewsResultWithinAMillimetreAndTwoTenthsOfADegree) {
  for (unsigned seed = 1; seed <= 5; ++seed) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    auto views = make_views(random_specs(15, 100 + seed), 0.2, 200 + seed);
    perturb_flange_poses(views, {0.5, 0.05, {3, 9}}, 300 + seed);
    HandEyeOptions o;
    o.refine = true;
    const auto r = calibrate_hand_eye(views, camera_intrinsics(), {}, o);
    EXPECT_LT(translation_error_mm(r.calibration.T_flange_camera, true_flange_camera()), 1.0);
    EXPECT_LT(rotation_error_deg(r.calibration.T_flange_camera, true_flange_camera()), 0.2);
    ASSERT_EQ(r.outliers.size(), 2u);
    EXPECT_EQ(r.outliers[0].name, "pose_3");
    EXPECT_EQ(r.outliers[1].name, "pose_9");
    EXPECT_EQ(r.calibration.poses_used, 13);
    EXPECT_THAT(r.warnings, ::testing::Contains(HasSubstr("view 'pose_3' left out")));
    EXPECT_TRUE(r.refinement_tried);
    EXPECT_FALSE(r.refinement_kept) << r.refinement_decision;
    EXPECT_FALSE(r.calibration.refined);
    EXPECT_THAT(r.refinement_decision, HasSubstr("refinement rejected, closed form kept"));
    EXPECT_TRUE(r.calibration.T_flange_camera.isApprox(r.closed_form_T_flange_camera, 1e-12));
    EXPECT_GT(r.held_out_refined_px, 0.95 * r.held_out_closed_form_px);
    for (const auto& m : r.methods) EXPECT_GT(m.held_out_rms_px, 0) << to_string(m.method);
  }
}

// The other side: a precise arm (as stated by the user) and noisy corners (0.8 px,
// a small far board). Here the closed form carries the board-pose noise, the
// refinement averages it out, predicts held-out views better, and is kept.
TEST(HandEyeSelection, PreciseArmAndNoisyCornersTheRefinementIsKept) {
  for (unsigned seed = 1; seed <= 4; ++seed) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    auto views = make_views(random_specs(15, 100 + seed), 0.8, 200 + seed);
    perturb_flange_poses(views, {0.02, 0.002, {}}, 300 + seed);
    HandEyeOptions o;
    o.refine = true;
    o.robot_accuracy_mm = 0.03;  // UR5e's repeatability, for an arm calibrated in absolute terms
    o.robot_accuracy_deg = 0.003;
    const auto r = calibrate_hand_eye(views, camera_intrinsics(), {}, o);
    EXPECT_TRUE(r.refinement_kept) << r.refinement_decision;
    EXPECT_TRUE(r.calibration.refined);
    EXPECT_THAT(r.refinement_decision, HasSubstr("refinement kept"));
    EXPECT_LT(r.held_out_refined_px, 0.95 * r.held_out_closed_form_px);
    EXPECT_TRUE(r.calibration.T_flange_camera.isApprox(r.refined_T_flange_camera, 1e-12));
    const double closed_deg = rotation_error_deg(r.closed_form_T_flange_camera, true_flange_camera());
    const double chosen_deg = rotation_error_deg(r.calibration.T_flange_camera, true_flange_camera());
    EXPECT_LT(chosen_deg, closed_deg);
    EXPECT_LT(translation_error_mm(r.calibration.T_flange_camera, true_flange_camera()), 0.5);
    EXPECT_LT(chosen_deg, 0.1);
  }
}

TEST(HandEyeCalibration, EveryMethodAfterRefinementWithinHalfMillimetreAndTenthDegree) {
  const auto views = make_views(random_specs(15, 21), 0.2, 22);
  for (HandEyeMethod m : {HandEyeMethod::tsai, HandEyeMethod::park, HandEyeMethod::horaud, HandEyeMethod::andreff,
                          HandEyeMethod::daniilidis}) {
    HandEyeOptions o;
    o.method = m;
    o.refine = true;
    o.robot_accuracy_mm = o.robot_accuracy_deg = 0;  // the synthetic arm's poses are exact
    const auto r = calibrate_hand_eye(views, camera_intrinsics(), {}, o);
    SCOPED_TRACE(to_string(m));
    EXPECT_EQ(r.winner, m);
    EXPECT_EQ(r.calibration.method, to_string(m));
    EXPECT_TRUE(r.calibration.refined);
    EXPECT_LE(r.reprojection_rms_px, r.closed_form_reprojection_rms_px + 1e-9);
    EXPECT_LT(translation_error_mm(r.calibration.T_flange_camera, true_flange_camera()), 0.5);
    EXPECT_LT(rotation_error_deg(r.calibration.T_flange_camera, true_flange_camera()), 0.1);
    EXPECT_LT(translation_error_mm(r.T_base_target, true_base_target()), 0.5);
    EXPECT_LT(r.reprojection_rms_px, 0.35);
    EXPECT_EQ(r.calibration.poses_used, 15);
    ASSERT_EQ(r.methods.size(), 5u);
    EXPECT_EQ(r.methods.front().method, m);
    // Before refinement each method is already close (cross-check) ...
    for (const auto& mr : r.methods) {
      EXPECT_TRUE(mr.ok) << to_string(mr.method) << ": " << mr.error;
      EXPECT_LT(translation_error_mm(mr.T_flange_camera, true_flange_camera()), 5.0) << to_string(mr.method);
      EXPECT_LT(mr.max_disagreement_mm, 10.0);
    }
    EXPECT_TRUE(r.warnings.empty()) << ::testing::PrintToString(r.warnings);
  }
}

TEST(HandEyeCalibration, DefaultPicksLowestReprojectionAndReportsQuality) {
  const auto views = make_views(random_specs(15, 31), 0.2, 32);
  const auto r = calibrate_hand_eye(views, camera_intrinsics(), {});
  EXPECT_EQ(r.methods.front().method, HandEyeMethod::tsai);
  double best = 1e9;
  for (const auto& m : r.methods)
    if (m.ok) best = std::min(best, m.reprojection_rms_px);
  for (const auto& m : r.methods)
    if (m.method == r.winner) {
      EXPECT_DOUBLE_EQ(m.reprojection_rms_px, best);
    }
  EXPECT_LE(r.reprojection_rms_px, best + 1e-9);  // refinement never makes it worse
  EXPECT_LT(translation_error_mm(r.calibration.T_flange_camera, true_flange_camera()), 0.5);
  EXPECT_LT(rotation_error_deg(r.calibration.T_flange_camera, true_flange_camera()), 0.1);
  ASSERT_EQ(r.quality.per_pose.size(), 15u);
  EXPECT_EQ(r.quality.per_pose[3].name, "pose_3");
  for (const auto& p : r.quality.per_pose) {
    EXPECT_LT(p.translation_mm, 2.0);
    EXPECT_LT(p.rotation_deg, 0.5);
    EXPECT_LT(p.reprojection_rms_px, 0.5);
  }
  EXPECT_GT(r.calibration.residual_mm, 0);
  EXPECT_LT(r.calibration.residual_mm, 2.0);
  EXPECT_GE(r.quality.distinct_rotation_axes, 3);
  EXPECT_GT(r.quality.max_relative_rotation_deg, 40);
  EXPECT_EQ(r.quality.motion_pairs_total, 105);
}

// A pose set OpenCV 4.6's Tsai gets wrong: consecutive motions alternate between a
// roll of ~179° about the optical axis and a near-pure translation (< 1°).
std::vector<PoseSpec> trap_specs() {
  std::vector<PoseSpec> specs;
  const double tilts[][2] = {{20, 0}, {-15, 20}, {0, -25}, {25, 15}, {-20, -20}, {10, 25}, {-25, 5}, {15, -15}};
  for (int i = 0; i < 8; ++i) {
    const double roll = (i % 2) ? 179.5 : 0.0;
    specs.push_back({0.25, tilts[i][0], tilts[i][1], roll, 0.0, 0.0});
    specs.push_back({0.27, tilts[i][0] + 0.3, tilts[i][1] - 0.2, roll + 0.4, 0.01, -0.008});  // ~0.5° away
  }
  return specs;
}

TEST(HandEyeCalibration, TsaiIsCorrectOnPosesThatBreakOpenCvTsai) {
  const auto views = make_views(trap_specs(), 0.2, 41, sideways_flange_camera());
  // Raw consecutive poses through cv::calibrateHandEye (what softpick does not do).
  std::vector<cv::Mat> Rg, tg, Rc, tc;
  const auto to_mat = [](const Eigen::Matrix3d& R) {
    cv::Mat m(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) m.at<double>(r, c) = R(r, c);
    return m;
  };
  const PinholeCamera camera(camera_intrinsics());
  for (const auto& v : views) {
    Rg.push_back(to_mat(v.T_base_flange.linear()));
    tg.push_back((cv::Mat_<double>(3, 1) << v.T_base_flange.translation().x(), v.T_base_flange.translation().y(),
                  v.T_base_flange.translation().z()));
    const Eigen::Isometry3d T_ct = sideways_flange_camera().inverse() * v.T_base_flange.inverse() * true_base_target();
    Rc.push_back(to_mat(T_ct.linear()));  // exact target poses: any error is the method's
    tc.push_back((cv::Mat_<double>(3, 1) << T_ct.translation().x(), T_ct.translation().y(), T_ct.translation().z()));
  }
  cv::Mat R, t;
  cv::calibrateHandEye(Rg, tg, Rc, tc, R, t, cv::CALIB_HAND_EYE_TSAI);
  Eigen::Isometry3d raw = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) raw.linear()(r, c) = R.at<double>(r, c);
    raw.translation()(r) = t.at<double>(r);
  }
  const double raw_mm = translation_error_mm(raw, sideways_flange_camera());
  const double raw_deg = rotation_error_deg(raw, sideways_flange_camera());
  RecordProperty("raw_opencv_tsai_error_mm", std::to_string(raw_mm));
  EXPECT_TRUE(raw_mm > 5.0 || raw_deg > 1.0) << "OpenCV's Tsai was right on this set: " << raw_mm << " mm, "
                                             << raw_deg << "°";

  // softpick's Tsai, unrefined, on the same (noisy) views: correct.
  HandEyeOptions o;
  o.refine = false;
  o.choose_best_method = false;
  const auto r = calibrate_hand_eye(views, camera_intrinsics(), {}, o);
  EXPECT_LT(translation_error_mm(r.calibration.T_flange_camera, sideways_flange_camera()), 2.0);
  EXPECT_LT(rotation_error_deg(r.calibration.T_flange_camera, sideways_flange_camera()), 0.2);
  EXPECT_LT(r.quality.motion_pairs_used, r.quality.motion_pairs_total);  // the bad pairs were dropped
  // And refined: within the tolerance.
  HandEyeOptions with_refinement;
  with_refinement.refine = true;
  const auto refined = calibrate_hand_eye(views, camera_intrinsics(), {}, with_refinement);
  EXPECT_LT(translation_error_mm(refined.calibration.T_flange_camera, sideways_flange_camera()), 0.5);
  EXPECT_LT(rotation_error_deg(refined.calibration.T_flange_camera, sideways_flange_camera()), 0.1);
  // The OpenCV methods, fed a pose walk with safe consecutive rotations, are not
  // fooled either (Andreff's linear solution is the most noise-sensitive in
  // translation on this set, so its bound is looser; the refinement removes that).
  for (const auto& m : refined.methods) {
    EXPECT_TRUE(m.ok) << to_string(m.method) << ": " << m.error;
    EXPECT_LT(translation_error_mm(m.T_flange_camera, sideways_flange_camera()),
              m.method == HandEyeMethod::andreff ? 10.0 : 3.0)
        << to_string(m.method);
    EXPECT_LT(rotation_error_deg(m.T_flange_camera, sideways_flange_camera()), 0.3) << to_string(m.method);
  }
}

TEST(HandEyeCalibration, ResultSavesAndLoadsAsAHandEyeFile) {
  const auto r = calibrate_hand_eye(make_views(random_specs(8, 81), 0.2, 82), camera_intrinsics(), {});
  testing::TempDir dir;
  save_hand_eye(dir / "hand_eye.yaml", r.calibration);
  const HandEyeCalibration back = load_hand_eye(dir / "hand_eye.yaml");
  EXPECT_EQ(back.method, r.calibration.method);
  EXPECT_EQ(back.poses_used, 8);
  EXPECT_NEAR(back.residual_mm, r.calibration.residual_mm, 1e-9);
  EXPECT_TRUE(back.T_flange_camera.isApprox(r.calibration.T_flange_camera, 1e-12));
}

TEST(HandEyeCalibration, SolveTsaiLenzOnExactMotionsIsExact) {
  const Eigen::Isometry3d X = true_flange_camera();
  std::vector<Eigen::Isometry3d> A, B;
  for (const auto& rv : {Eigen::Vector3d(0.4, 0.1, 0), Eigen::Vector3d(0, 0.5, 0.2), Eigen::Vector3d(0.1, 0, 0.7)}) {
    Eigen::Isometry3d a = Eigen::Isometry3d::Identity();
    a.linear() = matrix_from_rotation_vector(rv);
    a.translation() = Eigen::Vector3d(0.1, -0.05, 0.02) + rv;
    A.push_back(a);
    B.push_back(X.inverse() * a * X);
  }
  const Eigen::Isometry3d S = solve_tsai_lenz(A, B);
  EXPECT_LT(translation_error_mm(S, X), 1e-6);
  EXPECT_LT(rotation_error_deg(S, X), 1e-6);
  EXPECT_THROW(solve_tsai_lenz({A[0]}, {B[0]}), GeometryError);
}

TEST(HandEyeCalibration, SafePoseOrderKeepsConsecutiveRotationsInTheBand) {
  const auto views = make_views(trap_specs(), 0, 1);
  std::vector<Eigen::Isometry3d> poses;
  for (const auto& v : views) poses.push_back(v.T_base_flange);
  const auto order = safe_pose_order(poses, 5, 110);
  ASSERT_GE(order.size(), 3u);
  for (std::size_t i = 1; i < order.size(); ++i) {
    const double a = rotation_angle_between_rad(poses[order[i - 1]].linear(), poses[order[i]].linear()) / kDeg;
    EXPECT_GE(a, 5);
    EXPECT_LE(a, 110);
  }
}

TEST(HandEyeCalibration, RotationsAboutOneAxisGiveAWarning) {
  std::vector<PoseSpec> specs;
  for (int i = 0; i < 8; ++i) specs.push_back({0.25 + 0.005 * i, 0, 0, -70 + 20.0 * i, 0.003 * i, 0});
  const auto r = calibrate_hand_eye(make_views(specs, 0.2, 51), camera_intrinsics(), {});
  EXPECT_EQ(r.quality.distinct_rotation_axes, 1);
  EXPECT_THAT(::testing::PrintToString(r.warnings), HasSubstr("distinct axis"));
}

TEST(HandEyeCalibration, FewPosesAndLittleRotationGiveWarningsOrErrors) {
  std::vector<PoseSpec> small;
  for (int i = 0; i < 4; ++i) small.push_back({0.25, 4.0 * (i % 2), 4.0 * (i / 2), 3.0 * i, 0, 0});
  const auto r = calibrate_hand_eye(make_views(small, 0.2, 61), camera_intrinsics(), {});
  const std::string w = ::testing::PrintToString(r.warnings);
  EXPECT_THAT(w, HasSubstr("only 4 poses"));
  EXPECT_THAT(w, HasSubstr("span only"));
  // Two poses: an error that says how many are needed.
  const auto two = make_views(random_specs(2, 5), 0.2, 62);
  try {
    calibrate_hand_eye(two, camera_intrinsics(), {});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("at least 3 poses"));
  }
  // No rotation at all between poses: no motion pair is usable.
  std::vector<PoseSpec> none{{0.25, 10, 0, 0, 0, 0}, {0.26, 10, 0, 0, 0.01, 0}, {0.27, 10, 0, 0, 0, 0.01}};
  EXPECT_THROW(calibrate_hand_eye(make_views(none, 0.2, 63), camera_intrinsics(), {}), GeometryError);
}

TEST(HandEyeCalibration, MethodNames) {
  EXPECT_EQ(parse_hand_eye_method("daniilidis"), HandEyeMethod::daniilidis);
  EXPECT_EQ(to_string(HandEyeMethod::park), "park");
  try {
    parse_hand_eye_method("lenz");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("'lenz'"));
    EXPECT_THAT(e.what(), HasSubstr("tsai, park, horaud, andreff or daniilidis"));
  }
}

}  // namespace
}  // namespace softpick

namespace softpick {
namespace {

// A user who asks for Tsai gets Tsai: the method asked for is the method saved,
// its closed form unrefined unless refinement is asked for, and the file says which.
TEST(HandEyeCalibration, TheMethodAskedForIsTheMethodSavedAndRefinementIsAnExplicitChoice) {
  const auto views = make_views(random_specs(12, 31), 0.2, 32);
  for (HandEyeMethod m : {HandEyeMethod::tsai, HandEyeMethod::park, HandEyeMethod::andreff}) {
    SCOPED_TRACE(to_string(m));
    HandEyeOptions o;
    o.method = m;
    const auto r = calibrate_hand_eye(views, camera_intrinsics(), {}, o);
    EXPECT_EQ(r.winner, m);
    EXPECT_EQ(r.calibration.method, to_string(m));
    EXPECT_FALSE(r.calibration.refined);
    ASSERT_EQ(r.methods.front().method, m);
    EXPECT_TRUE(r.calibration.T_flange_camera.isApprox(r.methods.front().T_flange_camera, 1e-12));
    EXPECT_TRUE(r.calibration.T_flange_camera.isApprox(r.closed_form_T_flange_camera, 1e-12));
    o.refine = true;
    const auto refined = calibrate_hand_eye(views, camera_intrinsics(), {}, o);
    EXPECT_TRUE(refined.calibration.refined);
    EXPECT_TRUE(refined.closed_form_T_flange_camera.isApprox(r.closed_form_T_flange_camera, 1e-12));
    EXPECT_LE(refined.reprojection_rms_px, r.reprojection_rms_px + 1e-9);
  }
  HandEyeOptions tsai;
  EXPECT_EQ(tsai.method, HandEyeMethod::tsai) << "the design card's method is the default";
  EXPECT_FALSE(tsai.refine);
}

TEST(HandEyeCalibration, TheFileRecordsTheMethodAndWhetherItWasRefinedAndReadsOldFiles) {
  testing::TempDir dir;
  HandEyeCalibration c;
  c.T_flange_camera.translation() = Eigen::Vector3d(0.06, 0.0, 0.045);
  c.method = "park";
  c.refined = true;
  c.poses_used = 12;
  save_hand_eye(dir / "x.yaml", c);
  const auto back = load_hand_eye(dir / "x.yaml");
  EXPECT_EQ(back.method, "park");
  EXPECT_TRUE(back.refined);
  // Files from before the key: "+refined" in the method's name.
  std::ifstream in(dir / "x.yaml");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto at = text.find("refined: 1");
  ASSERT_NE(at, std::string::npos) << text;
  text.erase(at, std::string("refined: 1\n").size());
  text.replace(text.find("method: park"), std::string("method: park").size(), "method: \"tsai+refined\"");
  const auto old_file = dir.write("old.yaml", text);
  const auto old = load_hand_eye(old_file);
  EXPECT_EQ(old.method, "tsai");
  EXPECT_TRUE(old.refined);
}

}  // namespace
}  // namespace softpick
