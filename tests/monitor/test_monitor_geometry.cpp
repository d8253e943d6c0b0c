// The monitor's stereo geometry: already-rectified input and its checks, the
// disparity ↔ depth relation, and the calibration file `softpick calibrate stereo`
// writes (produced here by calibrate_stereo on synthetic views and written in the
// command's layout), read back into rectification maps; malformed files name the
// file and the key.
#include "softpick/monitor/stereo_geometry.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "softpick/calib/intrinsics_calibration.hpp"
#include "softpick/calib/stereo_calibration.hpp"
#include "softpick/core/atomic_file.hpp"
#include "softpick/core/errors.hpp"
#include "support/temp_dir.hpp"
#include "support/text_files.hpp"

namespace softpick::monitor {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

constexpr double kDeg = 3.14159265358979323846 / 180.0;

TEST(MonitorGeometry, RectifiedInputDefaultsToTheImageCentre) {
  const StereoRectifier r = rectified_input(400, 0.06, {320, 240});
  EXPECT_FALSE(r.rectifies());
  EXPECT_DOUBLE_EQ(r.geometry.cx_px, 159.5);
  EXPECT_DOUBLE_EQ(r.geometry.cy_px, 119.5);
  const StereoRectifier s = rectified_input(400, 0.06, {320, 240}, 2.5, 150, 110);
  EXPECT_DOUBLE_EQ(s.geometry.cx_px, 150);
  EXPECT_DOUBLE_EQ(s.geometry.cy_px, 110);
  EXPECT_DOUBLE_EQ(s.geometry.cx_offset_px, 2.5);
}

TEST(MonitorGeometry, DisparityAndDepthAreInverse) {
  const RectifiedStereo g = rectified_input(800, 0.06, {640, 480}, 3.0).geometry;
  EXPECT_DOUBLE_EQ(g.disparity_px(0.25), 800 * 0.06 / 0.25 + 3.0);
  const Eigen::Vector3d p = g.point_m(400, 100, g.disparity_px(0.25));
  EXPECT_NEAR(p.z(), 0.25, 1e-12);
  EXPECT_NEAR(p.x(), (400 - 319.5) * 0.25 / 800, 1e-12);
  EXPECT_NEAR(p.y(), (100 - 239.5) * 0.25 / 800, 1e-12);
  EXPECT_TRUE(g.point_m(10, 10, 3.0).array().isNaN().all()) << "d = cx_offset is at infinity";
  EXPECT_TRUE(g.point_m(10, 10, std::numeric_limits<double>::infinity()).array().isNaN().all());
  EXPECT_TRUE(g.point_m(10, 10, std::nan("")).array().isNaN().all());
}

TEST(MonitorGeometry, ErrorsNameTheBadValue) {
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no InputError");
  };
  EXPECT_THAT(message([] { rectified_input(0, 0.06, {320, 240}); }), AllOf(HasSubstr("focal_px"), HasSubstr("got 0")));
  EXPECT_THAT(message([] { rectified_input(400, -0.06, {320, 240}); }),
              AllOf(HasSubstr("baseline_m"), HasSubstr("-0.06")));
  EXPECT_THAT(message([] { rectified_input(std::nan(""), 0.06, {320, 240}); }),
              AllOf(HasSubstr("focal_px"), HasSubstr("nan")));
  EXPECT_THAT(message([] { rectified_input(400, 0.06, {0, 240}); }), AllOf(HasSubstr("image_size"), HasSubstr("0×240")));
  RectifiedStereo g = rectified_input(400, 0.06, {320, 240}).geometry;
  g.cx_offset_px = std::numeric_limits<double>::infinity();
  EXPECT_THAT(message([&] { validate(g); }), AllOf(HasSubstr("cx_offset_px"), HasSubstr("inf")));
}

TEST(MonitorGeometry, AlreadyRectifiedInputIsSharedNotCopied) {
  const StereoRectifier r = rectified_input(400, 0.06, {320, 240});
  const cv::Mat left(240, 320, CV_8UC3, cv::Scalar(1, 2, 3)), right(240, 320, CV_8UC3, cv::Scalar(4, 5, 6));
  cv::Mat l, rr;
  r.rectify(left, right, l, rr);
  EXPECT_EQ(l.data, left.data);
  EXPECT_EQ(rr.data, right.data);
  const cv::Mat small(120, 160, CV_8UC3);
  try {
    r.rectify(left, small, l, rr);
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), AllOf(HasSubstr("right"), HasSubstr("160×120"), HasSubstr("320×240")));
  }
}

// ---- the calibration file --------------------------------------------------------

CameraIntrinsics camera(double fx, double cx, double k1) {
  CameraIntrinsics k;
  k.image_width_px = 640;
  k.image_height_px = 480;
  k.fx_px = fx;
  k.fy_px = fx + 1.5;
  k.cx_px = cx;
  k.cy_px = 241;
  k.distortion = {k1, 0.03, 0.0004, -0.0002, 0};
  return k;
}

// p_right = R · p_left + T: the right camera 60 mm right of the left one, toed in.
Eigen::Isometry3d right_from_left() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(-4 * kDeg, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(0.7 * kDeg, Eigen::Vector3d::UnitZ()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(-0.060, 0.0008, 0.0015);
  return T;
}

std::vector<StereoView> views(const CameraIntrinsics& kl, const CameraIntrinsics& kr, int n, unsigned seed) {
  const PinholeCamera left(kl), right(kr);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(-1, 1);
  std::normal_distribution<double> noise(0, 0.15);
  const CheckerboardSpec spec;
  const Eigen::Vector3d centre((spec.cols - 1) * spec.square_mm * 5e-4, (spec.rows - 1) * spec.square_mm * 5e-4, 0);
  auto inside = [](const std::vector<cv::Point2f>& c) {
    for (const auto& p : c)
      if (p.x < 3 || p.y < 3 || p.x > 637 || p.y > 477) return false;
    return true;
  };
  std::vector<StereoView> out;
  while (static_cast<int>(out.size()) < n) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = (Eigen::AngleAxisd(30 * U(rng) * kDeg, Eigen::Vector3d::UnitX()) *
                  Eigen::AngleAxisd(30 * U(rng) * kDeg, Eigen::Vector3d::UnitY()) *
                  Eigen::AngleAxisd(30 * U(rng) * kDeg, Eigen::Vector3d::UnitZ()))
                     .toRotationMatrix();
    T.translation() = Eigen::Vector3d(0.03 + 0.04 * U(rng), 0.03 * U(rng), 0.25 + 0.05 * U(rng)) - T.linear() * centre;
    StereoView v;
    v.name = "pair_" + std::to_string(out.size());
    v.left_px = project_checkerboard(spec, left, T);
    v.right_px = project_checkerboard(spec, right, right_from_left() * T);
    if (!inside(v.left_px) || !inside(v.right_px)) continue;
    for (auto* side : {&v.left_px, &v.right_px})
      for (auto& p : *side) p += cv::Point2f(static_cast<float>(noise(rng)), static_cast<float>(noise(rng)));
    out.push_back(std::move(v));
  }
  return out;
}

cv::Mat eigen_mat(const auto& m) {
  cv::Mat out(static_cast<int>(m.rows()), static_cast<int>(m.cols()), CV_64F);
  for (int r = 0; r < out.rows; ++r)
    for (int c = 0; c < out.cols; ++c) out.at<double>(r, c) = m(r, c);
  return out;
}

/// A stereo file with only the pair's geometry, no R1 R2 P1 P2 (older files and
/// OpenCV's stereo_calib sample written without rectification).
void write_without_rectification(const std::filesystem::path& file, const StereoCalibrationResult& s) {
  replace_file_atomically(file, [&](const std::filesystem::path& temp) {
    cv::FileStorage fsw(temp.string(), cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
    fsw << "image_width" << s.left.image_width_px << "image_height" << s.left.image_height_px;
    fsw << "left_camera_matrix" << opencv_camera_matrix(s.left) << "left_distortion_coefficients"
        << opencv_distortion(s.left).reshape(1, 5);
    fsw << "right_camera_matrix" << opencv_camera_matrix(s.right) << "right_distortion_coefficients"
        << opencv_distortion(s.right).reshape(1, 5);
    fsw << "R" << eigen_mat(s.R) << "T" << eigen_mat(s.T_m);
    fsw.release();
  });
}

const StereoCalibrationResult& calibration() {
  static const StereoCalibrationResult r = [] {
    const CameraIntrinsics kl = camera(600, 322, -0.1), kr = camera(605, 317, -0.08);
    return calibrate_stereo(views(kl, kr, 12, 91), {}, kl, kr);
  }();
  return r;
}

/// Raw pixel that the maps send to rectified pixel (u, v) (maps in fixed point).
cv::Point2f raw_of(const cv::Mat& map1, const cv::Mat& map2, cv::Point2f rect) {
  cv::Mat fx, fy;
  cv::convertMaps(map1, map2, fx, fy, CV_32FC1);
  const int u = cvRound(rect.x), v = cvRound(rect.y);
  return {fx.at<float>(v, u), fy.at<float>(v, u)};
}

TEST(MonitorGeometry, LoadsWhatCalibrateStereoWrites) {
  const StereoCalibrationResult& s = calibration();
  const softpick::testing::TempDir dir;
  save_stereo_calibration(dir / "stereo.yaml", s);
  const StereoRectifier r = load_stereo_rectifier(dir / "stereo.yaml");
  ASSERT_TRUE(r.rectifies());
  EXPECT_EQ(r.geometry.image_size, cv::Size(640, 480));
  EXPECT_EQ(r.map_left_x.size(), cv::Size(640, 480));
  EXPECT_DOUBLE_EQ(r.geometry.focal_px, s.P1.at<double>(0, 0));
  EXPECT_DOUBLE_EQ(r.geometry.cx_px, s.P1.at<double>(0, 2));
  EXPECT_DOUBLE_EQ(r.geometry.cy_px, s.P1.at<double>(1, 2));
  EXPECT_NEAR(r.geometry.baseline_m, s.baseline_m, 1e-9) << "the rectified baseline is the pair's";
  EXPECT_NEAR(r.geometry.baseline_m, 0.060, 5e-4);
  EXPECT_NEAR(r.geometry.cx_offset_px, 0, 1e-9) << "calibrate stereo rectifies with CALIB_ZERO_DISPARITY";
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) EXPECT_DOUBLE_EQ(r.T_rect_left.linear()(i, j), s.R1.at<double>(i, j));

  // A corner pair of a view: rectified, both land on one row, and the maps send
  // the rectified pixels back to the raw corners.
  const CameraIntrinsics kl = camera(600, 322, -0.1), kr = camera(605, 317, -0.08);
  const StereoView v = views(kl, kr, 1, 5)[0];
  std::vector<cv::Point2f> rl, rr;
  cv::undistortPoints(v.left_px, rl, opencv_camera_matrix(kl), opencv_distortion(kl), s.R1, s.P1);
  cv::undistortPoints(v.right_px, rr, opencv_camera_matrix(kr), opencv_distortion(kr), s.R2, s.P2);
  for (std::size_t i = 0; i < rl.size(); i += 7) {
    EXPECT_NEAR(rl[i].y, rr[i].y, 1.0) << "corner " << i;
    const cv::Point2f back = raw_of(r.map_left_x, r.map_left_y, rl[i]);
    EXPECT_LT(cv::norm(back - v.left_px[i]), 1.0) << "corner " << i;
  }
  // Remapping runs on the calibrated size.
  cv::Mat l, rgt;
  r.rectify(cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(100)), cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(100)), l, rgt);
  EXPECT_EQ(l.size(), cv::Size(640, 480));
  EXPECT_EQ(l.at<cv::Vec3b>(240, 320), cv::Vec3b(100, 100, 100));
}

TEST(MonitorGeometry, RectifiesItselfWhenTheFileHasOnlyThePair) {
  const StereoCalibrationResult& s = calibration();
  const softpick::testing::TempDir dir;
  write_without_rectification(dir / "pair.yaml", s);
  const StereoRectifier r = load_stereo_rectifier(dir / "pair.yaml");
  EXPECT_NEAR(r.geometry.focal_px, s.P1.at<double>(0, 0), 1e-6);
  EXPECT_NEAR(r.geometry.baseline_m, s.baseline_m, 1e-9);
}

std::string load_error(const std::filesystem::path& file) {
  try {
    load_stereo_rectifier(file);
  } catch (const CalibrationError& e) {
    return e.what();
  }
  return "no CalibrationError";
}

/// The written file with one key's block replaced (or removed when `block` is empty).
std::filesystem::path edited(const softpick::testing::TempDir& dir, const std::string& name, const std::string& key,
                             const std::string& block) {
  save_stereo_calibration(dir / "good.yaml", calibration());
  const auto lines = softpick::testing::read_lines(dir / "good.yaml");
  std::string out;
  bool skipping = false;
  for (const std::string& l : lines) {
    const bool top = !l.empty() && l[0] != ' ';
    if (top) skipping = l.rfind(key + ":", 0) == 0;
    if (skipping) {
      if (top && !block.empty()) out += block + "\n";
      continue;
    }
    out += l + "\n";
  }
  return dir.write(name, out);
}

TEST(MonitorGeometry, MalformedFilesNameTheFileAndTheKey) {
  const softpick::testing::TempDir dir;
  const auto no_p2 = edited(dir, "no_p2.yaml", "P2", "");
  EXPECT_THAT(load_error(no_p2), AllOf(HasSubstr(no_p2.string()), HasSubstr("key 'P2'"), HasSubstr("missing")));

  const auto bad_shape = edited(dir, "shape.yaml", "left_camera_matrix",
                                "left_camera_matrix: !!opencv-matrix\n   rows: 2\n   cols: 3\n   dt: d\n"
                                "   data: [ 600., 0., 322., 0., 601.5, 241. ]");
  EXPECT_THAT(load_error(bad_shape), AllOf(HasSubstr(bad_shape.string()), HasSubstr("key 'left_camera_matrix'"),
                                           HasSubstr("3×3"), HasSubstr("2×3")));

  const auto not_rotation = edited(dir, "rot.yaml", "R",
                                   "R: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                                   "   data: [ 1., 0., 0., 0., 2., 0., 0., 0., 1. ]");
  EXPECT_THAT(load_error(not_rotation), AllOf(HasSubstr("key 'R'"), HasSubstr("rotation")));

  const auto mm = edited(dir, "mm.yaml", "T",
                         "T: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [ -60., 0.8, 1.5 ]");
  EXPECT_THAT(load_error(mm), AllOf(HasSubstr("key 'T'"), HasSubstr("millimetres")));

  const auto no_width = edited(dir, "width.yaml", "image_width", "");
  EXPECT_THAT(load_error(no_width), AllOf(HasSubstr(no_width.string()), HasSubstr("key 'image_width'")));

  const auto text = dir.write("text.yaml", "%YAML:1.0\nimage_width: wide\nimage_height: 480\n");
  EXPECT_THAT(load_error(text), AllOf(HasSubstr("key 'image_width'"), HasSubstr("integer")));

  EXPECT_THAT(load_error(dir / "missing.yaml"), AllOf(HasSubstr("missing.yaml"), HasSubstr("does not exist")));
}

}  // namespace
}  // namespace softpick::monitor
