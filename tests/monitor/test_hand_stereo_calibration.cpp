// Hand-to-stereo calibration (the paper's section III.A) on rendered rectified
// pairs of the 4 × 3 pattern in the palm at known poses: the six centres are found
// and sorted whatever the pattern's turn, the mid-point triangulation and Eqs. 1–5
// are exact on exact data, both the paper's and the general (PnP) solution land
// within 1 mm and 0.5° of the true gripper ← rectified-left transform, and a
// missing pattern is reported naming the image.
#include "softpick/monitor/hand_stereo_calibration.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "softpick/core/errors.hpp"
#include "softpick/core/pose.hpp"
#include "support/hand_pattern_render.hpp"

namespace softpick::monitor {
namespace {

using softpick::testing::HandPatternSceneParams;
using softpick::testing::render_hand_pattern;

constexpr double kDeg = M_PI / 180;

RectifiedStereo pair_geometry(const HandPatternSceneParams& p) {
  // Set directly: the calibration needs only these numbers.
  return RectifiedStereo{.focal_px = p.focal_px,
                         .baseline_m = p.baseline_m,
                         .cx_px = p.cx_px,
                         .cy_px = p.cy_px,
                         .cx_offset_px = p.cx_offset_px,
                         .image_size = cv::Size(p.width_px, p.height_px)};
}

/// The pattern `distance_m` in front of the pair's mid-point, facing it (its Z
/// towards the cameras, X along image x, Y up), then turned by `spin_deg` about its
/// own Z and tilted by `tilt_x_deg`, `tilt_y_deg` about the camera's x and y.
Eigen::Isometry3d pattern_pose(double distance_m, double spin_deg, double tilt_x_deg, double tilt_y_deg,
                               const Eigen::Vector2d& offset_m = Eigen::Vector2d::Zero(), double baseline_m = 0.06) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(tilt_x_deg * kDeg, Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(tilt_y_deg * kDeg, Eigen::Vector3d::UnitY()))
                   .toRotationMatrix() *
               Eigen::Vector3d(1, -1, -1).asDiagonal() *
               Eigen::AngleAxisd(spin_deg * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(baseline_m / 2 + offset_m.x(), offset_m.y(), distance_m);
  return T;
}

/// Where the pattern lies in the gripper: 95 mm down the gripper axis, turned.
HandPattern palm_pattern() {
  HandPattern pattern;
  pattern.T_gripper_palm = isometry_from_ur_pose({0.004, -0.003, 0.095, 0.2, 2.9, 0.4});
  return pattern;
}

HandPatternSceneParams scene(const HandPattern& pattern, const Eigen::Isometry3d& T_rect_pattern) {
  HandPatternSceneParams p;
  p.square_m = pattern.square_mm * 1e-3;
  p.thickness_m = pattern.thickness_mm * 1e-3;
  p.T_rect_pattern = T_rect_pattern;
  return p;
}

struct PoseError {
  double mm, deg;
};

PoseError error(const Eigen::Isometry3d& A, const Eigen::Isometry3d& B) {
  return {(A.translation() - B.translation()).norm() * 1e3,
          rotation_angle_between_rad(A.linear(), B.linear()) / kDeg};
}

TEST(HandStereoCalibration, FindsAndSortsTheSixCentresWhateverThePatternsTurn) {
  const HandPattern pattern;
  for (double spin_deg : {0.0, 37.0, 90.0, 150.0, 215.0, 300.0})
    for (bool coded : {true, false}) {
      HandPatternSceneParams p = scene(pattern, pattern_pose(0.25, spin_deg, 20, -25));
      p.colour_code_p0 = coded;
      const auto images = render_hand_pattern(p);
      for (const auto& [image, roi, truth] :
           {std::tuple(images.left, images.left_roi, images.left_px),
            std::tuple(images.right, images.right_roi, images.right_px)}) {
        const auto found = find_black_square_centres(image, roi);
        ASSERT_TRUE(found) << spin_deg << "°";
        for (int i = 0; i < 6; ++i) {
          // Blob centroids: the centroids of the squares' images, which at this
          // tilt lie up to 0.12 px from their centres' projections.
          EXPECT_NEAR((*found)[i].x, truth[i].x, 0.2) << "p" << i << " at " << spin_deg << "°";
          EXPECT_NEAR((*found)[i].y, truth[i].y, 0.2) << "p" << i << " at " << spin_deg << "°";
        }
      }
    }
}

TEST(HandStereoCalibration, MidpointTriangulationIsExactOnExactRaysAndSplitsSkewOnes) {
  const RectifiedStereo g{
      .focal_px = 600, .baseline_m = 0.05, .cx_px = 310, .cy_px = 245, .cx_offset_px = 12, .image_size = {640, 480}};
  const Eigen::Vector3d p(0.021, -0.013, 0.27);
  const cv::Point2d left(g.focal_px * p.x() / p.z() + g.cx_px, g.focal_px * p.y() / p.z() + g.cy_px);
  const cv::Point2d right(g.focal_px * (p.x() - g.baseline_m) / p.z() + g.cx_px + g.cx_offset_px, left.y);
  EXPECT_LT((triangulate_midpoint(g, left, right) - p).norm(), 1e-12);
  // One ray a pixel low in the right image: the midpoint is half-way between them.
  const Eigen::Vector3d skew = triangulate_midpoint(g, left, right + cv::Point2d(0, 1));
  EXPECT_NEAR(skew.y(), p.y() + 0.5 * p.z() / g.focal_px, 1e-5);
  EXPECT_NEAR(skew.z(), p.z(), 1e-4);
  // Zero disparity (after the cx offset): parallel rays.
  EXPECT_THROW(triangulate_midpoint(g, left, left + cv::Point2d(g.cx_offset_px, 0)), GeometryError);
}

TEST(HandStereoCalibration, PatternFrameIsEqs1To5OnExactPoints) {
  const HandPattern pattern;
  const Eigen::Isometry3d T = pattern_pose(0.24, 63, 15, 30, {0.01, -0.02});
  std::array<Eigen::Vector3d, 6> points;
  const auto layout = black_square_centres_in_pattern_m(pattern);
  for (int i = 0; i < 6; ++i) points[i] = T * layout[i];
  const Eigen::Isometry3d frame = pattern_frame_from_points(points);
  EXPECT_LT(error(frame, T).mm, 1e-9);
  EXPECT_LT(error(frame, T).deg, 1e-9);
  // The plain mean of the six lies square/6 along −X (what Eq. 5 corrects).
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& q : points) mean += q / 6;
  EXPECT_LT((mean - (T * Eigen::Vector3d(-pattern.square_mm * 1e-3 / 6, 0, 0))).norm(), 1e-12);
}

TEST(HandStereoCalibration, BothSolutionsAreWithinAMillimetreAndHalfADegreeOfTheTruth) {
  const HandPattern pattern = palm_pattern();
  struct Case {
    Eigen::Isometry3d T_rect_pattern;
    double cx_offset_px;
  };
  const std::vector<Case> cases{
      {pattern_pose(0.25, 0, 0, 0), 0},
      {pattern_pose(0.22, 25, 20, -15, {0.01, 0.015}), 0},
      {pattern_pose(0.28, 160, -25, 20, {-0.02, -0.01}), 0},
      {pattern_pose(0.25, 275, 30, 10, {0.0, 0.02}), 0},
      {pattern_pose(0.24, 70, -10, -30, {0.015, 0.0}), -60},  // a pair published with a cx offset
  };
  PoseError worst_paper{0, 0}, worst_general{0, 0}, worst_disagreement{0, 0}, worst_uncorrected{0, 0};
  for (std::size_t k = 0; k < cases.size(); ++k) {
    HandPatternSceneParams p = scene(pattern, cases[k].T_rect_pattern);
    p.cx_offset_px = cases[k].cx_offset_px;
    p.seed = static_cast<std::uint32_t>(k + 1);
    const auto images = render_hand_pattern(p);
    const HandStereoCalibration c = calibrate_hand_to_stereo(images.left, images.right, images.left_roi,
                                                             images.right_roi, pair_geometry(p), pattern);
    const Eigen::Isometry3d truth = T_gripper_pattern(pattern) * cases[k].T_rect_pattern.inverse();
    // The corrected centres are the centres' projections.
    for (int i = 0; i < 6; ++i) {
      EXPECT_LT(cv::norm(c.left_px[i] - images.left_px[i]), 0.08) << "case " << k << " p" << i;
      EXPECT_LT(cv::norm(c.right_px[i] - images.right_px[i]), 0.08) << "case " << k << " p" << i;
    }
    // The paper's centres as they are (no perspective correction): the same
    // equations, a little further off (the disparities carry the centroids' bias).
    HandStereoOptions plain;
    plain.perspective_correction = false;
    const HandStereoCalibration u = calibrate_hand_to_stereo(images.left, images.right, images.left_roi,
                                                             images.right_roi, pair_geometry(p), pattern, plain);
    const PoseError uncorrected = error(u.T_gripper_rect_paper, truth);
    EXPECT_LT(uncorrected.mm, 2.5) << "case " << k;
    EXPECT_LT(uncorrected.deg, 0.6) << "case " << k;
    worst_uncorrected = {std::max(worst_uncorrected.mm, uncorrected.mm), std::max(worst_uncorrected.deg, uncorrected.deg)};
    const PoseError paper = error(c.T_gripper_rect_paper, truth), general = error(c.T_gripper_rect_general, truth);
    EXPECT_LT(paper.mm, 1.0) << "case " << k;
    EXPECT_LT(paper.deg, 0.5) << "case " << k;
    EXPECT_LT(general.mm, 1.0) << "case " << k;
    EXPECT_LT(general.deg, 0.5) << "case " << k;
    EXPECT_LT(c.general_rms_px, 0.2) << "case " << k;
    // The reported disagreement is the two solutions' difference.
    const PoseError between = error(c.T_gripper_rect_paper, c.T_gripper_rect_general);
    EXPECT_NEAR(c.disagreement_mm, between.mm, 1e-9);
    EXPECT_NEAR(c.disagreement_deg, between.deg, 1e-9);
    worst_paper = {std::max(worst_paper.mm, paper.mm), std::max(worst_paper.deg, paper.deg)};
    worst_general = {std::max(worst_general.mm, general.mm), std::max(worst_general.deg, general.deg)};
    worst_disagreement = {std::max(worst_disagreement.mm, between.mm), std::max(worst_disagreement.deg, between.deg)};
  }
  std::printf(
      "hand-to-stereo, worst of %zu poses: paper %.3f mm %.3f°, general %.3f mm %.3f°, apart %.3f mm %.3f°; "
      "paper without the perspective correction %.3f mm %.3f°\n",
      cases.size(), worst_paper.mm, worst_paper.deg, worst_general.mm, worst_general.deg, worst_disagreement.mm,
      worst_disagreement.deg, worst_uncorrected.mm, worst_uncorrected.deg);
}

TEST(HandStereoCalibration, MissingPatternIsAGeometryErrorNamingTheImage) {
  const HandPattern pattern;
  HandPatternSceneParams p = scene(pattern, pattern_pose(0.25, 10, 5, 5));
  const auto with = render_hand_pattern(p);
  p.pattern_present = false;
  const auto without = render_hand_pattern(p);
  const RectifiedStereo g = pair_geometry(p);
  auto message = [&](const cv::Mat& left, const cv::Mat& right) {
    try {
      calibrate_hand_to_stereo(left, right, with.left_roi, with.right_roi, g, pattern);
    } catch (const GeometryError& e) {
      return std::string(e.what());
    }
    return std::string("no GeometryError");
  };
  EXPECT_THAT(message(with.left, without.right), ::testing::HasSubstr("the right image"));
  EXPECT_THAT(message(without.left, with.right), ::testing::HasSubstr("the left image"));
  EXPECT_THAT(message(without.left, without.right), ::testing::HasSubstr("the left (ROI"));
  EXPECT_THAT(message(without.left, without.right), ::testing::HasSubstr("and the right (ROI"));
  // A region that misses the pattern is the same as no pattern.
  EXPECT_FALSE(find_black_square_centres(with.left, cv::Rect(0, 0, 60, 60)));
}

}  // namespace
}  // namespace softpick::monitor
