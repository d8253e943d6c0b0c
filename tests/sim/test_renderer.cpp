// The simulated eye-in-hand camera against the TRUE camera model: fruit appear
// where the true intrinsics, distortion and hand–eye transform project them, the
// checkerboard is found by OpenCV at its true corner projections, and frames are
// reproducible.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "softpick/core/pose.hpp"
#include "softpick/sim/renderer.hpp"
#include "softpick/sim/scene.hpp"
#include "softpick/sim/world.hpp"
#include "softpick/vision/camera_model.hpp"

namespace softpick::sim {
namespace {

Scene scene(const std::string& name) {
  return load_scene(std::filesystem::path(SOFTPICK_SOURCE_DIR) / "config" / "scenes" / (name + ".yaml"));
}

const Eigen::Isometry3d kLook = isometry_from_ur_pose({0.0, -0.40, 0.45, M_PI, 0, 0});

/// The TRUE projection, computed from the scene's camera spec without the renderer.
Eigen::Vector2d true_pixel(const Scene& s, const Eigen::Isometry3d& T_base_flange, const Eigen::Vector3d& p_base) {
  const PinholeCamera cam(s.camera.intrinsics);
  return cam.project((T_base_flange * s.camera.T_flange_camera).inverse() * p_base);
}

/// Flange pose that puts the camera at `eye` looking at `target` (camera +z).
Eigen::Isometry3d flange_looking_at(const Scene& s, const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                                    double roll_rad = 0) {
  const Eigen::Vector3d z = (target - eye).normalized();
  Eigen::Vector3d x = Eigen::Vector3d::UnitX() - z * z.x();  // camera x roughly along base x
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Isometry3d T_base_camera = Eigen::Isometry3d::Identity();
  T_base_camera.linear() << x, y, z;
  T_base_camera.linear() = T_base_camera.linear() * Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T_base_camera.translation() = eye;
  return T_base_camera * s.camera.T_flange_camera.inverse();
}

Fruit sphere(double diameter_mm, const Eigen::Vector3d& centre) {
  Fruit f;
  f.type = "orange";
  f.diameter_mm = diameter_mm;
  f.semi_axes_m = Eigen::Vector3d::Constant(diameter_mm * 0.5e-3);
  f.colour_bgr = {20, 125, 240};
  f.position_m = centre;
  return f;
}

TEST(Renderer, FruitAppearsWhereTheTrueCameraProjectsIt) {
  Scene s = scene("static_table");
  s.fruit.count = 0;
  World w(s, 1);
  const double d_mm = 40;
  const std::vector<Eigen::Vector3d> centres{{0.06, -0.40, 0.02}, {0.11, -0.37, 0.02}, {0.00, -0.44, 0.02}};
  std::vector<std::uint64_t> ids;
  for (const auto& c : centres) ids.push_back(w.add_fruit(sphere(d_mm, c)));
  Renderer r(s, 1);
  const std::vector<Eigen::Isometry3d> poses{
      kLook,  // straight down
      flange_looking_at(s, {-0.05, -0.25, 0.38}, {0.05, -0.40, 0.0}),  // tilted ≈ 20°
      flange_looking_at(s, {0.20, -0.45, 0.40}, {0.06, -0.40, 0.0}, 0.4),
  };
  for (std::size_t p = 0; p < poses.size(); ++p) {
    RenderTruth truth;
    const cv::Mat img = r.render(w, poses[p], 0.0, 0, &truth);
    ASSERT_EQ(img.type(), CV_8UC3);
    for (std::size_t i = 0; i < ids.size(); ++i) {
      SCOPED_TRACE(::testing::Message() << "pose " << p << " fruit " << i);
      const cv::Mat mask = truth.fruit_id == static_cast<int>(ids[i]);
      const cv::Moments m = cv::moments(mask, true);
      ASSERT_GT(m.m00, 500) << "fruit visible";
      const Eigen::Vector2d centroid(m.m10 / m.m00, m.m01 / m.m00);
      const Eigen::Vector2d expected = true_pixel(s, poses[p], centres[i]);
      EXPECT_LT((centroid - expected).norm(), 0.5) << "centroid " << centroid.transpose() << " expected "
                                                   << expected.transpose();
      // The image agrees with the truth mask: orange (R > G > B) at the centre.
      const cv::Vec3b c = img.at<cv::Vec3b>(static_cast<int>(expected.y() + 0.5), static_cast<int>(expected.x() + 0.5));
      EXPECT_GT(c[2], c[1]);
      EXPECT_GT(c[1], c[0]);
    }
  }
}

TEST(Renderer, CheckerboardIsFoundAtItsTrueCornersFromManyPoses) {
  Scene s = scene("calibration");
  World w(s, 1);
  Renderer r(s, 1);
  const auto& cb = s.checkerboard;
  const Eigen::Vector3d centre = 0.5 * (cb.corner_base_m(0, 0) + cb.corner_base_m(cb.cols - 1, cb.rows - 1));
  // Eight views from straight down to ≈ 25° tilt, from all sides, with some roll.
  std::vector<Eigen::Isometry3d> poses{kLook};
  for (int i = 0; i < 7; ++i) {
    const double az = i * 2 * M_PI / 7, tilt = (8.0 + 17.0 * (i % 3) / 2.0) * M_PI / 180, dist = 0.33 + 0.02 * (i % 2);
    const Eigen::Vector3d eye =
        centre + dist * Eigen::Vector3d(std::sin(tilt) * std::cos(az), std::sin(tilt) * std::sin(az), std::cos(tilt));
    poses.push_back(flange_looking_at(s, eye, centre, 0.3 * std::sin(3.0 * i)));
  }
  for (std::size_t p = 0; p < poses.size(); ++p) {
    SCOPED_TRACE(::testing::Message() << "pose " << p);
    const cv::Mat img = r.render(w, poses[p], 0.0, p);
    cv::Mat grey;
    cv::cvtColor(img, grey, cv::COLOR_BGR2GRAY);
    std::vector<cv::Point2f> found;
    ASSERT_TRUE(cv::findChessboardCorners(grey, cv::Size(cb.cols, cb.rows), found,
                                          cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE));
    cv::cornerSubPix(grey, found, cv::Size(5, 5), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-4));
    ASSERT_EQ(found.size(), static_cast<std::size_t>(cb.cols * cb.rows));
    double worst = 0, sum2 = 0;
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (const auto& f : found) {
      Eigen::Vector2d best(1e9, 1e9);
      for (int j = 0; j < cb.rows; ++j)
        for (int i = 0; i < cb.cols; ++i) {
          const Eigen::Vector2d e = Eigen::Vector2d(f.x, f.y) - true_pixel(s, poses[p], cb.corner_base_m(i, j));
          if (e.norm() < best.norm()) best = e;
        }
      worst = std::max(worst, best.norm());
      sum2 += best.squaredNorm();
      mean += best / static_cast<double>(found.size());
    }
    EXPECT_LT(worst, 0.3) << "worst corner error [px]; rms " << std::sqrt(sum2 / found.size()) << ", mean "
                          << mean.transpose();
  }
}

TEST(Renderer, SameSeedAndFrameGiveIdenticalImages) {
  const Scene s = scene("slow_belt");
  World a(s, 9), b(s, 9), c(s, 10);
  Renderer ra(s, 9), rb(s, 9), rc(s, 10);
  const cv::Mat ia = ra.render(a, kLook, 0.0, 3), ib = rb.render(b, kLook, 0.0, 3), ic = rc.render(c, kLook, 0.0, 3);
  EXPECT_EQ(cv::norm(ia, ib, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(ia, ic, cv::NORM_L1), 0.0);
  // Another frame index draws other noise; same inputs again give the same frame.
  const cv::Mat ia4 = ra.render(a, kLook, 0.0, 4);
  EXPECT_GT(cv::norm(ia, ia4, cv::NORM_L1), 0.0);
  EXPECT_EQ(cv::norm(ia, ra.render(a, kLook, 0.0, 3), cv::NORM_INF), 0.0);
}

TEST(Renderer, BeltTextureMovesWithTheBelt) {
  Scene s = scene("slow_belt");
  s.camera.noise_sigma = 0;
  s.camera.exposure_s = 0;
  s.lighting.variation_amplitude = 0;
  s.fruit.spawn_interval_s = 1e3;  // an almost empty belt
  World w(s, 1);
  while (!w.fruits().empty()) w.remove_fruit(w.fruits().front().id, "test");
  Renderer r(s, 1);
  const double dt = 0.05;  // 5 mm of belt travel
  cv::Mat a, b;
  cv::cvtColor(r.render(w, kLook, 10.0), a, cv::COLOR_BGR2GRAY);
  cv::cvtColor(r.render(w, kLook, 10.0 + dt), b, cv::COLOR_BGR2GRAY);
  a.convertTo(a, CV_64F), b.convertTo(b, CV_64F);
  const cv::Rect centre(220, 140, 200, 200);  // near the optical axis, where distortion is small
  const cv::Point2d shift = cv::phaseCorrelate(a(centre), b(centre));
  const Eigen::Vector3d p0 = w.belt_point(w.belt_s(Eigen::Vector3d(0.06, -0.40, 0)), 0);
  const Eigen::Vector2d expected =
      true_pixel(s, kLook, p0 + Eigen::Vector3d(0.1 * dt, 0, 0)) - true_pixel(s, kLook, p0);
  EXPECT_NEAR(shift.x, expected.x(), 0.3);
  EXPECT_NEAR(shift.y, expected.y(), 0.3);
}

TEST(Renderer, MotionBlurIsSpeedTimesExposureInPixels) {
  const Scene fast = scene("fast_belt");
  Renderer r(fast, 1);
  const Eigen::Vector2d b = r.blur_vector_px(kLook);
  const double depth = (kLook * fast.camera.T_flange_camera).translation().z() - fast.belt.height_m;
  EXPECT_NEAR(b.norm(), 0.3 * 0.004 * 618.4 / depth, 0.05);  // ≈ 1.8 px
  EXPECT_GT(std::fabs(b.x()), 10 * std::fabs(b.y())) << "the belt runs along the image rows";
  Renderer still(scene("static_table"), 1);
  EXPECT_EQ(still.blur_vector_px(kLook), Eigen::Vector2d::Zero());
}

TEST(Renderer, LightingGainFollowsTheScene) {
  Scene s = scene("calibration");
  s.checkerboard.enabled = false;
  s.camera.noise_sigma = 0;
  s.lighting.variation_amplitude = 0.3;
  s.lighting.variation_period_s = 4.0;
  World w(s, 1);
  Renderer r(s, 1);
  const double bright = cv::mean(r.render(w, kLook, 1.0))[1];  // sin = 1: gain 1.3
  const double dark = cv::mean(r.render(w, kLook, 3.0))[1];    // sin = −1: gain 0.7
  EXPECT_NEAR(bright / dark, 1.3 / 0.7, 0.03);
}

// ---- the hard directional light ----------------------------------------------------

/// Mean BGR of a 5×5 patch around the true pixel of a base-frame point.
cv::Vec3d patch_at(const cv::Mat& img, const Scene& s, const Eigen::Isometry3d& T_base_flange,
                   const Eigen::Vector3d& p) {
  const Eigen::Vector2d px = true_pixel(s, T_base_flange, p);
  const cv::Rect r(static_cast<int>(std::lround(px.x())) - 2, static_cast<int>(std::lround(px.y())) - 2, 5, 5);
  const cv::Scalar m = cv::mean(img(r));
  return {m[0], m[1], m[2]};
}

/// The static table, empty, without noise or gain changes, with one 70 mm orange
/// resting at the look pose's centre (its centre 35 mm above the belt).
Scene single_fruit_table() {
  Scene s = scene("static_table");
  s.fruit.count = 0;
  s.distractors = {};
  s.camera.noise_sigma = 0;
  s.lighting.variation_amplitude = 0;
  return s;
}
const Eigen::Vector3d kFruitCentre(0.0, -0.40, 0.035);

TEST(Renderer, HardLightShadesTheFarSideAndCastsAShadowAwayFromTheLight) {
  Scene s = single_fruit_table();
  const Scene diffuse = s;
  s.lighting.hard_light = HardLightSpec{.azimuth_deg = 0, .elevation_deg = 30, .ambient = 0.1};  // towards +x
  const double belt_lit = 0.1 + 0.9 * 0.5;  // ambient + (1 − ambient)·sin 30°
  World w(s, 1), wd(diffuse, 1);
  w.add_fruit(sphere(70, kFruitCentre));
  wd.add_fruit(sphere(70, kFruitCentre));
  Renderer r(s, 1), rd(diffuse, 1);
  RenderTruth truth, truth_diffuse;
  const cv::Mat img = r.render(w, kLook, 0.0, 0, &truth), img_diffuse = rd.render(wd, kLook, 0.0, 0, &truth_diffuse);
  // The light changes the pixels, not where the fruit is.
  EXPECT_EQ(cv::norm(truth.fruit_id, truth_diffuse.fruit_id, cv::NORM_INF), 0.0);

  // The fruit: the point whose normal faces the light (n = l) gets all of it, the
  // point facing away at 60° from the top only the ambient share (orange R = 240).
  const double r_m = 0.035;
  const Eigen::Vector3d lit = kFruitCentre + r_m * Eigen::Vector3d(std::sqrt(3.0) / 2, 0, 0.5);
  const Eigen::Vector3d dark = kFruitCentre + r_m * Eigen::Vector3d(-std::sqrt(3.0) / 2, 0, 0.5);
  EXPECT_GT(patch_at(img, s, kLook, lit)[2], 225.0);
  EXPECT_NEAR(patch_at(img, s, kLook, dark)[2], 0.1 * 240, 4.0);

  // The belt: lit at 30° it has belt_lit of the diffuse table's brightness, and in
  // the cast shadow (centred 35 mm / tan 30° = 61 mm from the fruit, away from
  // the light, 70 mm long each way along it) only the ambient share.
  const Eigen::Vector3d lit_belt(0.09, -0.40, 0.0), shadow(-0.09, -0.40, 0.0);
  auto green_ratio = [&](const Eigen::Vector3d& p) {  // hard light over diffuse, green channel
    return patch_at(img, s, kLook, p)[1] / patch_at(img_diffuse, s, kLook, p)[1];
  };
  EXPECT_NEAR(green_ratio(lit_belt), belt_lit, 0.02);
  EXPECT_NEAR(green_ratio(shadow), 0.1, 0.02);
  // Across the light, beside the fruit, no shadow.
  const Eigen::Vector3d beside(0.0, -0.45, 0.0);
  EXPECT_NEAR(green_ratio(beside), belt_lit, 0.02);
}

TEST(Renderer, HardLightFollowsItsSweep) {
  const HardLightSpec h{.azimuth_deg = 90, .elevation_deg = 40, .ambient = 0.1, .azimuth_sweep_deg = 90,
                        .elevation_sweep_deg = 15, .sweep_period_s = 20};
  auto angles = [&](double t) {
    const Eigen::Vector3d l = h.direction_at(t);
    EXPECT_NEAR(l.norm(), 1.0, 1e-12);
    return Eigen::Vector2d(std::atan2(l.y(), l.x()) * 180 / M_PI, std::asin(l.z()) * 180 / M_PI);
  };
  EXPECT_NEAR((angles(0) - Eigen::Vector2d(90, 40)).norm(), 0, 1e-9);
  EXPECT_NEAR((angles(5) - Eigen::Vector2d(180, 55)).norm(), 0, 1e-9);
  EXPECT_NEAR((angles(15) - Eigen::Vector2d(0, 25)).norm(), 0, 1e-9);

  // The shadow turns with the light: towards −y at t = 0 (light across the belt
  // from +y, 40°), towards −x at t = 15 s (light along +x, 25°).
  Scene s = single_fruit_table();
  s.lighting.hard_light = h;
  World w(s, 1);
  w.add_fruit(sphere(70, kFruitCentre));
  Renderer r(s, 1);
  const cv::Mat at0 = r.render(w, kLook, 0.0), at15 = r.render(w, kLook, 15.0);
  const Eigen::Vector3d minus_y = kFruitCentre + Eigen::Vector3d(0, -0.06, -0.035);
  const Eigen::Vector3d minus_x = kFruitCentre + Eigen::Vector3d(-0.08, 0, -0.035);
  EXPECT_LT(patch_at(at0, s, kLook, minus_y)[1], 0.3 * patch_at(at15, s, kLook, minus_y)[1]);
  EXPECT_LT(patch_at(at15, s, kLook, minus_x)[1], 0.3 * patch_at(at0, s, kLook, minus_x)[1]);
}

}  // namespace
}  // namespace softpick::sim
