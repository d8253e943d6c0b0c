// Hand–eye calibration on real data (tests/data/tabb_rwhe_dataset1), against the
// answer its authors published and against OpenCV's own solvers on the same input.
#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <algorithm>

#include "softpick/calib/hand_eye_calibration.hpp"
#include "softpick/core/pose.hpp"
#include "support/tabb_dataset.hpp"

namespace softpick {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;
double mm(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) { return 1e3 * (a.translation() - b.translation()).norm(); }
double deg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) { return rotation_angle_between_rad(a.linear(), b.linear()) / kDeg; }

Eigen::Isometry3d opencv_hand_eye(const test::TabbDataset& d, const std::vector<std::size_t>& idx, cv::HandEyeCalibrationMethod m) {
  std::vector<cv::Mat> Rg, tg, Rc, tc;
  for (std::size_t i : idx) {
    const auto split = [](const Eigen::Isometry3d& T, std::vector<cv::Mat>& Rs, std::vector<cv::Mat>& ts) {
      cv::Mat R(3, 3, CV_64F), t(3, 1, CV_64F);
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) R.at<double>(r, c) = T.linear()(r, c);
        t.at<double>(r) = T.translation()(r);
      }
      Rs.push_back(R);
      ts.push_back(t);
    };
    split(d.T_base_flange[i], Rg, tg);
    split(d.T_camera_target[i], Rc, tc);
  }
  cv::Mat R, t;
  cv::calibrateHandEye(Rg, tg, Rc, tc, R, t, m);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) X.linear()(r, c) = R.at<double>(r, c);
    X.translation()(r) = t.at<double>(r);
  }
  return X;
}

// softpick's Tsai–Lenz is OpenCV's on real poses: fed the same motions (every pair
// i < j, in OpenCV's direction), the two agree to round-off. What makes softpick's
// default result differ from cv::calibrateHandEye's on this set is what it does
// around the solver: pairs rotating less than 5° are dropped (452 of 3741 here) and
// one view that disagrees with all others is left out.
TEST(HandEyeRealData, TsaiLenzIsOpenCvsTsaiOnTheRealPoses) {
  const auto d = test::load_tabb_dataset();
  std::vector<std::size_t> all;
  for (std::size_t i = 0; i < d.names.size(); ++i) all.push_back(i);
  std::vector<Eigen::Isometry3d> A, B;
  for (std::size_t i = 0; i < all.size(); ++i)
    for (std::size_t j = i + 1; j < all.size(); ++j) {
      A.push_back(d.T_base_flange[j].inverse() * d.T_base_flange[i]);
      B.push_back(d.T_camera_target[j] * d.T_camera_target[i].inverse());
    }
  const Eigen::Isometry3d ours = solve_tsai_lenz(A, B);
  const Eigen::Isometry3d theirs = opencv_hand_eye(d, all, cv::CALIB_HAND_EYE_TSAI);
  EXPECT_LT(mm(ours, theirs), 1e-6);
  EXPECT_LT(deg(ours, theirs), 1e-6);
}

// The full set: the closed forms (all of them) are off the authors' published
// answer by 0.25–0.7° and 25–45 mm; with rotations of at most 33° and the board
// 1.6–2.1 m away the hand–eye translation is poorly determined by AX = XB. The
// refinement, with the arm's error in the model, predicts held-out views 45 % better
// than Tsai's closed form, so it is kept, and lands within 0.25° of the published
// rotation. One view (image76) disagrees with every other by 17 mm / 1.8°: it is
// left out.
TEST(HandEyeRealData, TheRefinementEarnsItsPlaceOnRealPosesAndTheBadViewIsLeftOut) {
  const auto d = test::load_tabb_dataset();
  HandEyeOptions o;
  o.refine = true;
  const auto r = calibrate_hand_eye(test::tabb_views(d), d.intrinsics, d.board, o);
  ASSERT_EQ(r.outliers.size(), 1u);
  EXPECT_EQ(r.outliers[0].name, "image76");
  EXPECT_GT(r.outliers[0].translation_mm, 10.0);
  EXPECT_EQ(r.calibration.poses_used, 87);
  EXPECT_TRUE(r.refinement_kept) << r.refinement_decision;
  EXPECT_LT(r.held_out_refined_px, 0.6 * r.held_out_closed_form_px);
  EXPECT_LT(r.held_out_refined_px, 2.5);
  EXPECT_LT(deg(r.calibration.T_flange_camera, d.published_T_flange_camera), 0.25);
  EXPECT_GT(deg(r.closed_form_T_flange_camera, d.published_T_flange_camera), 0.4);
  EXPECT_LT(r.reprojection_rms_px, 2.2);
  // Every method's held-out error is reported. Andreff's linear closed form
  // (rotation and translation solved together) predicts this set nearly as well
  // as the refinement (2.08 px): the one to ask for here with --method andreff.
  for (const auto& m : r.methods) {
    EXPECT_TRUE(m.ok) << to_string(m.method) << ": " << m.error;
    EXPECT_GT(m.held_out_rms_px, 0.9 * r.held_out_refined_px) << to_string(m.method);
    if (m.method != HandEyeMethod::andreff) {
      EXPECT_GT(m.held_out_rms_px, 1.25 * r.held_out_refined_px) << to_string(m.method);
    }
  }
}

// The size of set: 8 poses, 11 disjoint subsets of the real data. On each
// the refinement predicts the held-out poses better and is kept; the chosen
// rotation is nearer the published one than the closed form's (median 0.31° against
// 0.65°, in 9 of the 11).
TEST(HandEyeRealData, EightPoseSubsetsKeepTheRefinementAndHalveTheRotationError) {
  const auto d = test::load_tabb_dataset();
  const auto& Z = d.published_T_flange_camera;
  HandEyeOptions o;
  o.refine = true;
  std::vector<double> chosen_deg, closed_deg;
  int nearer = 0;
  for (std::size_t start = 0; start < 11; ++start) {
    SCOPED_TRACE("subset " + std::to_string(start));
    std::vector<std::size_t> idx;
    for (std::size_t k = 0; k < 8; ++k) idx.push_back(start + k * 11);
    const auto r = calibrate_hand_eye(test::tabb_views(d, idx), d.intrinsics, d.board, o);
    EXPECT_TRUE(r.refinement_kept) << r.refinement_decision;
    chosen_deg.push_back(deg(r.calibration.T_flange_camera, Z));
    closed_deg.push_back(deg(r.closed_form_T_flange_camera, Z));
    if (chosen_deg.back() < closed_deg.back()) ++nearer;
  }
  std::sort(chosen_deg.begin(), chosen_deg.end());
  std::sort(closed_deg.begin(), closed_deg.end());
  EXPECT_LT(chosen_deg[5], 0.4);
  EXPECT_LT(chosen_deg[5], 0.6 * closed_deg[5]);
  EXPECT_GE(nearer, 8);
  EXPECT_LT(chosen_deg.back(), 1.0);
}

}  // namespace
}  // namespace softpick
