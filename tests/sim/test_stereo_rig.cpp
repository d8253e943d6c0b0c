// The simulated stereo pair on the gripper (issue 14) against its own truth and the
// pinhole model: a parallel pair is row-aligned, the disparity of a surface point
// is f·B/Z, a squeeze narrows the silhouette by what the contact planes predict,
// the fingers hide part of the fruit, the seed fixes the images, and the published
// intrinsics and poses predict the right pixel even with toe-in and distortion.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "softpick/core/errors.hpp"
#include "softpick/sim/soft_gripper.hpp"
#include "softpick/sim/stereo_rig.hpp"
#include "softpick/vision/camera_model.hpp"

namespace softpick::sim {
namespace {

cv::Mat grey(const cv::Mat& bgr) {
  cv::Mat g, f;
  cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
  g.convertTo(f, CV_32F);
  return f;
}

/// Where the left patch around (u, v) is found in the right image near the
/// predicted pixel: integer row offset, sub-pixel column and the correlation.
struct PatchMatch {
  int dv = 0;
  double u_right = 0;
  double score = 0;
};

PatchMatch match_patch(const cv::Mat& left_grey, const cv::Mat& right_grey, int u, int v, double u_pred, int v_pred,
                       int half = 7, int search_u = 10, int search_v = 3) {
  const cv::Rect templ_rect(u - half, v - half, 2 * half + 1, 2 * half + 1);
  const int u0 = static_cast<int>(std::lround(u_pred)) - search_u - half;
  const cv::Rect search(u0, v_pred - search_v - half, 2 * (half + search_u) + 1, 2 * (half + search_v) + 1);
  cv::Mat score;
  cv::matchTemplate(right_grey(search), left_grey(templ_rect), score, cv::TM_CCOEFF_NORMED);
  cv::Point best;
  double best_score = 0;
  cv::minMaxLoc(score, nullptr, &best_score, nullptr, &best);
  double sub = 0;
  if (best.x > 0 && best.x + 1 < score.cols) {  // parabola through the peak and its neighbours
    const float l = score.at<float>(best.y, best.x - 1), c = score.at<float>(best.y, best.x),
                r = score.at<float>(best.y, best.x + 1);
    const double denom = l - 2 * c + r;
    if (denom < 0) sub = 0.5 * (l - r) / denom;
  }
  return {v_pred - search_v + best.y - v, u0 + half + best.x + sub, best_score};
}

/// Skin pixels of the left view whose whole patch is skin, on a grid over the
/// fruit's central disc: where the surface faces the cameras, so that a patch
/// looks the same to both (the views are 15° apart: towards the limb they
/// foreshorten a patch differently and its best match drifts from its centre's
/// disparity).
/// Also, the right camera must see the same skin around the point: not a finger
/// that hides it from there only. `right_pixel` maps a left pixel's truth point to
/// the right image.
template <typename RightPixel>
std::vector<cv::Point> skin_samples(const StereoTruthView& left, const StereoTruthView& right, int half, int step,
                                    RightPixel right_pixel) {
  auto patch_is_skin = [&](const StereoTruthView& t) {
    cv::Mat eroded;
    cv::erode(t.label == StereoTruthView::skin, eroded,
              cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * half + 3, 2 * half + 3)));
    return eroded;
  };
  const cv::Mat left_ok = patch_is_skin(left), right_ok = patch_is_skin(right);
  std::vector<cv::Point> pts;
  const cv::Rect box = cv::boundingRect(left.label == StereoTruthView::skin);
  const cv::Point2d centre(box.x + box.width / 2.0, box.y + box.height / 2.0);
  const double radius = 0.55 * std::min(box.width, box.height) / 2;
  for (int v = box.y; v < box.y + box.height; v += step)
    for (int u = box.x; u < box.x + box.width; u += step) {
      if (cv::norm(cv::Point2d(u, v) - centre) > radius || !left_ok.at<std::uint8_t>(v, u)) continue;
      const cv::Vec3f q = left.point_gripper_m.at<cv::Vec3f>(v, u);
      const Eigen::Vector2d r = right_pixel(Eigen::Vector3d(q[0], q[1], q[2]));
      const cv::Point rp(static_cast<int>(std::lround(r.x())), static_cast<int>(std::lround(r.y())));
      if (!cv::Rect(0, 0, right.label.cols, right.label.rows).contains(rp) || !right_ok.at<std::uint8_t>(rp)) continue;
      if (cv::norm(right.point_gripper_m.at<cv::Vec3f>(rp) - q) > 1e-3) continue;  // another surface there
      pts.emplace_back(u, v);
    }
  return pts;
}

/// The right pixel of a G point, by the published right camera.
auto right_projector(const StereoRigTruth& truth) {
  return [camera = PinholeCamera(truth.intrinsics(StereoSide::right)),
          T = truth.T_gripper_camera(StereoSide::right).inverse()](const Eigen::Vector3d& p_gripper) {
    return camera.project(T * p_gripper);
  };
}

HeldFruitState apple(double squeeze_mm = 0) {
  HeldFruitState f;
  f.diameter_m = 0.070;
  f.colour_bgr = {40, 45, 185};
  f.squeeze_mm = squeeze_mm;
  f.texture_seed = 7;
  return f;
}

TEST(StereoRig, ParallelPairIsRowAlignedAndDisparityIsFocalTimesBaselineOverDepth) {
  const StereoRigRenderer rig;
  const StereoRigTruth truth(rig);
  cv::Mat left, right;
  rig.render(apple(), left, right);
  const StereoTruthView t = truth.view(apple(), StereoSide::left);
  const cv::Mat lg = grey(left), rg = grey(right);
  const double fB = rig.spec().focal_px * rig.spec().baseline_m;
  const auto samples = skin_samples(t, truth.view(apple(), StereoSide::right), 7, 6, right_projector(truth));
  ASSERT_GE(samples.size(), 60u);
  const auto right_pixel = right_projector(truth);
  int on_row = 0;
  std::vector<double> errors_px;
  for (const auto& p : samples) {
    const double z = t.depth_m.at<float>(p);
    // The geometry: the surface point seen at (u, v) projects into the right
    // camera at (u − f·B/Z, v) exactly.
    const cv::Vec3f q = t.point_gripper_m.at<cv::Vec3f>(p);
    const Eigen::Vector2d r = right_pixel(Eigen::Vector3d(q[0], q[1], q[2]));
    EXPECT_NEAR(r.y(), p.y, 1e-3);
    EXPECT_NEAR(p.x - r.x(), fB / z, 1e-3);
    // The images: the right image shows the same skin there.
    const PatchMatch m = match_patch(lg, rg, p.x, p.y, p.x - fB / z, p.y);
    ASSERT_GT(m.score, 0.85) << "at " << p;
    on_row += m.dv == 0;
    errors_px.push_back(std::abs((p.x - m.u_right) - fB / z));
  }
  // Every textured point appears on its own row in the right image...
  EXPECT_EQ(on_row, static_cast<int>(samples.size()));
  // ... at the disparity the depth predicts. A 15 × 15 patch of a sphere seen 15°
  // apart is sheared between the views (its disparity changes by ~0.15 px per row
  // towards the top), which moves its best match by a few tenths where it is steep.
  std::sort(errors_px.begin(), errors_px.end());
  EXPECT_LT(errors_px[errors_px.size() / 2], 0.15);
  EXPECT_LT(errors_px[errors_px.size() * 9 / 10], 0.45);
  EXPECT_LT(errors_px.back(), 1.0);
}

TEST(StereoRig, TruthPointsProjectToTheirPixelsInBothCameras) {
  StereoRigSpec spec;
  spec.toe_in_deg = 2;
  spec.distortion = {-0.06, 0.01, 0, 0, 0};
  const StereoRigRenderer rig(spec);
  const StereoRigTruth truth(rig);
  for (StereoSide side : {StereoSide::left, StereoSide::right}) {
    const StereoTruthView t = truth.view(apple(2), side);
    const PinholeCamera camera(truth.intrinsics(side));
    const Eigen::Isometry3d T_camera_gripper = truth.T_gripper_camera(side).inverse();
    int checked = 0;
    for (int v = 0; v < t.label.rows; v += 7)
      for (int u = 0; u < t.label.cols; u += 7) {
        if (t.label.at<std::uint8_t>(v, u) == StereoTruthView::background) continue;
        const cv::Vec3f q = t.point_gripper_m.at<cv::Vec3f>(v, u);
        const Eigen::Vector3d p = T_camera_gripper * Eigen::Vector3d(q[0], q[1], q[2]);
        EXPECT_NEAR(p.z(), t.depth_m.at<float>(v, u), 1e-6);
        const Eigen::Vector2d px = camera.project(p);
        EXPECT_NEAR(px.x(), u, 2e-3);
        EXPECT_NEAR(px.y(), v, 2e-3);
        ++checked;
      }
    EXPECT_GT(checked, 300);
  }
}

TEST(StereoRig, PublishedIntrinsicsAndPosesPredictTheRightPixelWithToeInAndDistortion) {
  // What a calibration would find and rectify with: the truth's intrinsics and the
  // left → right transform carry a left pixel's surface point to where the right
  // image shows the same skin.
  StereoRigSpec spec;
  spec.toe_in_deg = 4;
  spec.distortion = {-0.08, 0.02, 0.0005, -0.0003, 0};
  const StereoRigRenderer rig(spec);
  const StereoRigTruth truth(rig);
  cv::Mat left, right;
  rig.render(apple(1), left, right);
  const StereoTruthView t = truth.view(apple(1), StereoSide::left);
  const PinholeCamera right_camera(truth.intrinsics(StereoSide::right));
  const Eigen::Isometry3d T_right_left = truth.T_left_right().inverse();
  const Eigen::Isometry3d T_left_gripper = truth.T_gripper_camera(StereoSide::left).inverse();
  const cv::Mat lg = grey(left), rg = grey(right);
  // (The sampling uses the right camera's pose directly; the check below goes
  // through the left camera and T_left_right, as a calibrated pair would.)
  const auto samples = skin_samples(t, truth.view(apple(1), StereoSide::right), 7, 8, right_projector(truth));
  ASSERT_GE(samples.size(), 40u);
  std::vector<double> errors_px;
  for (const auto& p : samples) {
    const cv::Vec3f q = t.point_gripper_m.at<cv::Vec3f>(p);
    const Eigen::Vector2d pred =
        right_camera.project(T_right_left * (T_left_gripper * Eigen::Vector3d(q[0], q[1], q[2])));
    const int v_pred = static_cast<int>(std::lround(pred.y()));
    const PatchMatch m = match_patch(lg, rg, p.x, p.y, pred.x(), v_pred, 7, 4, 3);
    ASSERT_GT(m.score, 0.85) << "at " << p;
    EXPECT_LE(std::abs(v_pred + m.dv - pred.y()), 1.0) << "at " << p;
    errors_px.push_back(std::abs(m.u_right - pred.x()));
  }
  std::sort(errors_px.begin(), errors_px.end());  // as in the parallel pair's test
  EXPECT_LT(errors_px[errors_px.size() / 2], 0.2);
  EXPECT_LT(errors_px[errors_px.size() * 9 / 10], 0.5);
  EXPECT_LT(errors_px.back(), 1.0);
}

/// Silhouette (non-background truth pixels) of one row.
int silhouette_width_px(const StereoTruthView& t, int row) {
  return cv::countNonZero(t.label.row(row) != StereoTruthView::background);
}

/// Pixel centres of `row` inside the projection of the clipped fruit's cross
/// section, from the contact planes and the published camera: the expectation.
int expected_width_px(const StereoRigTruth& truth, const HeldFruitState& f, double grasp_point_m) {
  const ContactTruth c = truth.contacts(f);
  const PinholeCamera camera(truth.intrinsics(StereoSide::left));
  const Eigen::Isometry3d T_camera_gripper = truth.T_gripper_camera(StereoSide::left).inverse();
  const double a = f.diameter_m / 2, clip = c.width_m / 2;
  double u_min = 1e9, u_max = -1e9;
  auto add = [&](double x, double y) {
    const Eigen::Vector2d px = camera.project(T_camera_gripper * Eigen::Vector3d(x, y, grasp_point_m));
    u_min = std::min(u_min, px.x());
    u_max = std::max(u_max, px.x());
  };
  for (int i = 0; i < 20000; ++i) {  // the boundary of the clipped circle
    const double th = 2 * M_PI * i / 20000;
    const double x = a * std::cos(th), y = a * std::sin(th);
    if (std::abs(x) <= clip) add(x, y);
    const double s = c.contact_radius_y_m * (2.0 * i / 19999 - 1);
    add(clip, s);
    add(-clip, s);
  }
  return static_cast<int>(std::floor(u_max) - std::ceil(u_min)) + 1;
}

TEST(StereoRig, SqueezeNarrowsTheSilhouetteByWhatTheContactPlanesPredict) {
  StereoRigSpec spec;
  spec.fingers.visible = false;  // the bare fruit's silhouette
  const StereoRigRenderer rig(spec);
  const StereoRigTruth truth(rig);
  // The fruit's centre is on the optical axis (v = cy = 239.5); row 240 is 0.2 mm
  // off its equator, which changes the width by < 0.01 px.
  const int row = 240;
  std::vector<int> widths;
  for (double squeeze_mm : {0.0, 1.5, 3.0, 4.5}) {
    const HeldFruitState f = apple(squeeze_mm);
    const StereoTruthView t = truth.view(f, StereoSide::left);
    const int expected = expected_width_px(truth, f, spec.grasp_point_m);
    EXPECT_NEAR(silhouette_width_px(t, row), expected, 1) << squeeze_mm << " mm";
    // The image shows the same silhouette against the plain background.
    cv::Mat left, right;
    rig.render(f, left, right);
    cv::Mat diff;
    cv::absdiff(left.row(row), cv::Scalar(spec.background_bgr[0], spec.background_bgr[1], spec.background_bgr[2]),
                diff);
    cv::Mat channels[3];
    cv::split(diff, channels);
    const cv::Mat differs = cv::max(cv::max(channels[0], channels[1]), channels[2]) > 20;
    EXPECT_NEAR(cv::countNonZero(differs), expected, 1) << squeeze_mm << " mm";
    widths.push_back(silhouette_width_px(t, row));
    EXPECT_DOUBLE_EQ(truth.contacts(f).width_m, f.diameter_m - 2e-3 * squeeze_mm);
  }
  // Narrower with every step (the edges are the contact faces' near rims, nearer
  // the cameras than the free fruit's limb, so 2 × 4.5 mm shows as ≈ 12 px).
  for (std::size_t i = 1; i < widths.size(); ++i) EXPECT_LT(widths[i], widths[i - 1]);
  EXPECT_GE(widths.front() - widths.back(), 10);
}

TEST(StereoRig, FingersHidePartOfTheFruitButNotItsFront) {
  StereoRigSpec bare_spec;
  bare_spec.fingers.visible = false;
  const StereoRigRenderer with(StereoRigSpec{}), bare(bare_spec);
  const HeldFruitState f = apple(2.0);
  const StereoTruthView t_with = StereoRigTruth(with).view(f, StereoSide::left);
  const StereoTruthView t_bare = StereoRigTruth(bare).view(f, StereoSide::left);
  const cv::Mat fruit_bare =
      (t_bare.label == StereoTruthView::skin) | (t_bare.label == StereoTruthView::contact_face);
  const cv::Mat hidden = fruit_bare & (t_with.label == StereoTruthView::finger);
  const int hidden_px = cv::countNonZero(hidden);
  EXPECT_GT(hidden_px, 500);
  EXPECT_LT(hidden_px, cv::countNonZero(fruit_bare) / 4);
  // The finger is nearer than the fruit surface it hides.
  for (int v = 0; v < hidden.rows; v += 3)
    for (int u = 0; u < hidden.cols; u += 3)
      if (hidden.at<std::uint8_t>(v, u)) {
        EXPECT_LT(t_with.depth_m.at<float>(v, u), t_bare.depth_m.at<float>(v, u));
      }
  // Where the fingers are, the image is their grey, not the apple's red.
  cv::Mat left, right;
  with.render(f, left, right);
  const cv::Scalar finger_mean = cv::mean(left, hidden);
  EXPECT_LT(std::abs(finger_mean[2] - finger_mean[0]), 15);
  const cv::Scalar fruit_mean = cv::mean(left, fruit_bare & ~hidden);
  EXPECT_GT(fruit_mean[2] - fruit_mean[0], 50);
  // The fruit's centre stays in view.
  const cv::Point centre(static_cast<int>(with.spec().cx_used_px() + 0.5 * with.spec().focal_px * 0.06 / 0.25),
                         240);
  EXPECT_EQ(t_with.label.at<std::uint8_t>(centre), StereoTruthView::skin);
}

TEST(StereoRig, SameStateGivesIdenticalImagesAndTheSeedChangesTheSkin) {
  const StereoRigRenderer a, b;
  cv::Mat l1, r1, l2, r2;
  a.render(apple(1), l1, r1);
  b.render(apple(1), l2, r2);
  EXPECT_EQ(cv::norm(l1, l2, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(r1, r2, cv::NORM_INF), 0);
  // Another skin: the fruit's pixels change a lot.
  HeldFruitState other = apple(1);
  other.texture_seed = 8;
  a.render(other, l2, r2);
  const cv::Mat fruit = StereoRigTruth(a).view(other, StereoSide::left).label == StereoTruthView::skin;
  cv::Mat d;
  cv::absdiff(l1, l2, d);
  EXPECT_GT(cv::mean(d, fruit)[2], 8.0);
  // Another frame: only the sensor noise changes (σ = 1 grey level).
  HeldFruitState later = apple(1);
  later.frame_index = 1;
  a.render(later, l2, r2);
  cv::absdiff(l1, l2, d);
  EXPECT_GT(cv::mean(d)[0], 0.3);
  EXPECT_LT(cv::mean(d)[0], 2.5);
}

TEST(StereoRig, SwungRigSeesAContactFaceThatTheSideViewSeesEdgeOn) {
  StereoRigSpec side, swung;
  side.fingers.visible = swung.fingers.visible = false;
  swung.view_yaw_deg = 40;
  const HeldFruitState f = apple(3.0);
  auto face_px = [&](const StereoRigSpec& spec) {
    const StereoRigRenderer rig(spec);
    return cv::countNonZero(StereoRigTruth(rig).view(f, StereoSide::left).label == StereoTruthView::contact_face);
  };
  EXPECT_LT(face_px(side), 100);
  EXPECT_GT(face_px(swung), 1000);
  // Swung, the cameras still look at the grasp point.
  const StereoRigRenderer rig(swung);
  const Eigen::Vector3d mid = 0.5 * (StereoRigTruth(rig).T_gripper_camera(StereoSide::left).translation() +
                                     StereoRigTruth(rig).T_gripper_camera(StereoSide::right).translation());
  EXPECT_NEAR((mid - Eigen::Vector3d(0, 0, swung.grasp_point_m)).norm(), swung.standoff_m, 1e-12);
  EXPECT_GT(mid.x(), 0.1);  // round towards the +x finger
}

TEST(StereoRig, QvgaSeesTheSameFruitAtHalfTheScale) {
  StereoRigSpec vga, qvga = StereoRigSpec::qvga();
  vga.fingers.visible = qvga.fingers.visible = false;
  const StereoRigRenderer big(vga), small(qvga);
  const int w_big = silhouette_width_px(StereoRigTruth(big).view(apple(), StereoSide::left), 240);
  const int w_small = silhouette_width_px(StereoRigTruth(small).view(apple(), StereoSide::left), 120);
  EXPECT_NEAR(w_small, w_big / 2.0, 1.5);
  cv::Mat left, right;
  small.render(apple(), left, right);
  EXPECT_EQ(left.size(), cv::Size(320, 240));
}

TEST(StereoRig, BadSpecOrStateThrowsInputErrorNamingTheValue) {
  StereoRigSpec spec;
  spec.baseline_m = 0;
  EXPECT_THROW({ const StereoRigRenderer r(spec); }, InputError);
  spec = {};
  spec.standoff_m = 0.03;
  try {
    const StereoRigRenderer r(spec);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("standoff_m"), std::string::npos) << e.what();
  }
  const StereoRigRenderer rig;
  cv::Mat l, r;
  HeldFruitState f = apple(30);  // more than 0.6 × the 35 mm radius
  try {
    rig.render(f, l, r);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("squeeze_mm"), std::string::npos) << e.what();
  }
  f = apple();
  f.centre_offset_m = {0, -0.24, 0};  // into the cameras
  EXPECT_THROW(rig.render(f, l, r), InputError);
}

TEST(FruitSqueeze, LinearFromContactAndReachesTheBruiseAtTheDamagePressure) {
  const SoftGripper gripper;
  const FruitSqueezeModel model;
  const double d = 0.070;
  const double p_contact = gripper.contact_pressure_kpa(d), p_damage = gripper.damage_pressure_kpa(d);
  EXPECT_DOUBLE_EQ(squeeze_mm_at_pressure(gripper, d, p_contact - 1), 0.0);
  EXPECT_NEAR(squeeze_mm_at_pressure(gripper, d, p_damage), model.damage_squeeze_mm, 1e-9);
  const double k = fruit_stiffness_kpa_per_mm(gripper, d);
  EXPECT_NEAR(squeeze_mm_at_pressure(gripper, d, p_contact + 10) - squeeze_mm_at_pressure(gripper, d, p_contact + 5),
              5 / k, 1e-9);
  // At the 50 kPa supply: 15 kPa contact, 85 kPa damage → (50 − 15) · 4.5 / 70.
  EXPECT_NEAR(squeeze_mm_at_pressure(gripper, d, 50), 2.25, 1e-9);
  // Capped where the fingers bottom out.
  EXPECT_DOUBLE_EQ(squeeze_mm_at_pressure(gripper, d, 1e4), 0.4 * 35);
}

TEST(FruitSqueeze, SqueezedPastTheBruiseExactlyWhenTheGripperCallsItDamaged) {
  const SoftGripper gripper;
  const FruitSqueezeModel model;
  for (double d_mm = 30; d_mm <= 85; d_mm += 2.5)
    for (double p = 0; p <= 60; p += 0.5) {
      const double d = d_mm * 1e-3;
      // The gripper damages only a fruit it holds: one its fingertips reach.
      const bool damaged = p > gripper.contact_pressure_kpa(d) && p > gripper.damage_pressure_kpa(d);
      const bool bruised = squeeze_mm_at_pressure(gripper, d, p) > model.damage_squeeze_mm + 1e-9;
      EXPECT_EQ(damaged, bruised) << d_mm << " mm at " << p << " kPa";
    }
}

}  // namespace
}  // namespace softpick::sim
