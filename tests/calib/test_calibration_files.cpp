// Calibration files: round trips in both intrinsics formats and for hand-eye,
// format detection, files written by OpenCV's calibration sample and tutorial and
// by ROS camera_calibration, malformed files with their error messages, and
// atomic replacement.
#include "softpick/calib/calibration_files.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "softpick/core/atomic_file.hpp"
#include "softpick/core/errors.hpp"

namespace softpick {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;

const fs::path kData = fs::path(SOFTPICK_SOURCE_DIR) / "tests" / "calib" / "data";

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_text(const fs::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary);
  out << text;
}

// Every test gets its own folder under the system temp dir, removed afterwards.
class CalibrationFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("softpick_calib_" + std::string(info->name()) + "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  fs::path file(const std::string& name, const std::string& text) const {
    const fs::path p = dir_ / name;
    write_text(p, text);
    return p;
  }
  // Names in dir_ that look like atomic_file's temporaries (".name.tmp-PID-N.ext").
  std::vector<std::string> temporaries() const {
    std::vector<std::string> found;
    for (const auto& e : fs::directory_iterator(dir_))
      if (e.path().filename().string().find(".tmp-") != std::string::npos) found.push_back(e.path().string());
    return found;
  }
  fs::path dir_;
};

CameraIntrinsics awkward_intrinsics() {
  // Values with no short decimal form, so a format that loses digits shows up.
  CameraIntrinsics k;
  k.camera_name = "eye in hand: left #1";
  k.image_width_px = 1280;
  k.image_height_px = 1024;
  k.fx_px = 1234.0 / 3.0;
  k.fy_px = 1000.0 * std::sqrt(2.0) / 3.0;
  k.cx_px = 640.0 + 1.0 / 7.0;
  k.cy_px = 511.5 - std::exp(-3.0);
  k.skew = 1e-7 / 3.0;
  k.distortion = {-0.123456789012345678, 1.0 / 11.0, -3.3e-5 / 7.0, 2.0e-4 / 3.0, -std::pow(2.0, -30) * 5.0};
  return k;
}

CameraIntrinsics sim_nominal_intrinsics() {
  CameraIntrinsics k;
  k.camera_name = "sim_eye_in_hand";
  k.image_width_px = 640;
  k.image_height_px = 480;
  k.fx_px = k.fy_px = 610;
  k.cx_px = 320;
  k.cy_px = 240;
  k.distortion = {-0.12, 0.05, 0, 0, 0};
  return k;
}

HandEyeCalibration sim_nominal_hand_eye() {
  HandEyeCalibration c;
  c.T_flange_camera = Eigen::Isometry3d::Identity();
  c.T_flange_camera.translation() = Eigen::Vector3d(0.060, 0.000, 0.045);
  c.method = "nominal";
  c.poses_used = 0;
  c.residual_mm = -1;
  c.residual_deg = -1;
  return c;
}

void expect_rel_near(double expected, double actual, const char* what) {
  EXPECT_NEAR(actual, expected, 1e-12 * std::max(1.0, std::abs(expected))) << what;
}

void expect_same_intrinsics(const CameraIntrinsics& a, const CameraIntrinsics& b) {
  EXPECT_EQ(a.camera_name, b.camera_name);
  EXPECT_EQ(a.image_width_px, b.image_width_px);
  EXPECT_EQ(a.image_height_px, b.image_height_px);
  expect_rel_near(a.fx_px, b.fx_px, "fx");
  expect_rel_near(a.fy_px, b.fy_px, "fy");
  expect_rel_near(a.cx_px, b.cx_px, "cx");
  expect_rel_near(a.cy_px, b.cy_px, "cy");
  EXPECT_NEAR(b.skew, a.skew, 1e-12 * std::abs(a.skew) + 1e-300) << "skew";
  for (std::size_t i = 0; i < 5; ++i)
    EXPECT_NEAR(b.distortion[i], a.distortion[i], 1e-12 * std::abs(a.distortion[i])) << "distortion " << i;
}

// The CalibrationError thrown while loading `path` (fails the test if none is).
CalibrationError load_error(const fs::path& path) {
  try {
    load_intrinsics(path);
  } catch (const CalibrationError& e) {
    return e;
  }
  ADD_FAILURE() << "no CalibrationError loading " << path;
  return CalibrationError(path.string(), 0, "", "no error");
}

CalibrationError hand_eye_error(const fs::path& path) {
  try {
    load_hand_eye(path);
  } catch (const CalibrationError& e) {
    return e;
  }
  ADD_FAILURE() << "no CalibrationError loading " << path;
  return CalibrationError(path.string(), 0, "", "no error");
}

// A valid OpenCV intrinsics file in which one piece can be replaced.
std::string opencv_intrinsics(const std::string& camera_matrix_data = "610., 0., 320., 0., 610., 240., 0., 0., 1.",
                              const std::string& distortion = "rows: 1\n   cols: 5\n   dt: d\n   data: [ -0.12, 0.05, 0., 0., 0. ]",
                              const std::string& width = "image_width: 640\n") {
  return "%YAML:1.0\n---\n" + width +
         "image_height: 480\n"
         "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ " +
         camera_matrix_data +
         " ]\n"
         "distortion_coefficients: !!opencv-matrix\n   " +
         distortion + "\n";
}

std::string ros_intrinsics(const std::string& distortion_model = "plumb_bob",
                           const std::string& distortion = "rows: 1\n  cols: 5\n  data: [-0.12, 0.05, 0, 0, 0]",
                           const std::string& camera_matrix_data = "610, 0, 320, 0, 610, 240, 0, 0, 1") {
  return "image_width: 640\nimage_height: 480\ncamera_name: cam\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [" +
         camera_matrix_data + "]\ndistortion_model: " + distortion_model + "\ndistortion_coefficients:\n  " +
         distortion + "\n";
}

std::string hand_eye_text(const std::string& data) {
  return "%YAML:1.0\n---\nT_flange_camera: !!opencv-matrix\n   rows: 4\n   cols: 4\n   dt: d\n   data: [ " + data +
         " ]\nmethod: tsai\nposes_used: 12\nresidual_mm: 0.8\nresidual_deg: 0.1\n";
}

// ---- round trips -----------------------------------------------------------------

TEST_F(CalibrationFiles, OpenCvRoundTripKeepsEveryValueAndTheReport) {
  const CameraIntrinsics k = awkward_intrinsics();
  IntrinsicsReport report;
  report.rms_px = 0.1 / 3.0;
  report.per_view_errors_px = {0.25 / 3.0, 1.0 / 7.0, 0.3};
  report.dropped_views = {"view_007.png", "view 12: blurred", "#13"};
  const fs::path p = dir_ / "intrinsics.yaml";
  save_intrinsics(p, k, IntrinsicsFormat::opencv, report);

  IntrinsicsReport loaded_report;
  const CameraIntrinsics loaded = load_intrinsics(p, &loaded_report);
  expect_same_intrinsics(k, loaded);
  expect_rel_near(report.rms_px, loaded_report.rms_px, "rms_px");
  ASSERT_EQ(loaded_report.per_view_errors_px.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i)
    expect_rel_near(report.per_view_errors_px[i], loaded_report.per_view_errors_px[i], "per view");
  EXPECT_EQ(loaded_report.dropped_views, report.dropped_views);
  EXPECT_TRUE(temporaries().empty());
}

TEST_F(CalibrationFiles, OpenCvRoundTripWithEmptyReport) {
  const fs::path p = dir_ / "intrinsics.yml";
  save_intrinsics(p, sim_nominal_intrinsics());
  IntrinsicsReport loaded_report;
  loaded_report.rms_px = 3;  // must be overwritten
  loaded_report.dropped_views = {"stale"};
  expect_same_intrinsics(sim_nominal_intrinsics(), load_intrinsics(p, &loaded_report));
  EXPECT_LT(loaded_report.rms_px, 0);
  EXPECT_TRUE(loaded_report.per_view_errors_px.empty());
  EXPECT_TRUE(loaded_report.dropped_views.empty());
}

TEST_F(CalibrationFiles, RosRoundTripKeepsEveryValue) {
  const CameraIntrinsics k = awkward_intrinsics();
  const fs::path p = dir_ / "camera_info.yaml";
  save_intrinsics(p, k, IntrinsicsFormat::ros);
  IntrinsicsReport report;
  report.rms_px = 2;
  expect_same_intrinsics(k, load_intrinsics(p, &report));
  EXPECT_LT(report.rms_px, 0) << "a ROS file has no report";
  EXPECT_TRUE(temporaries().empty());
}

TEST_F(CalibrationFiles, RosFileHasCameraCalibrationParsersLayout) {
  const fs::path p = dir_ / "camera_info.yaml";
  save_intrinsics(p, sim_nominal_intrinsics(), IntrinsicsFormat::ros);
  EXPECT_EQ(read_text(p),
            "image_width: 640\n"
            "image_height: 480\n"
            "camera_name: sim_eye_in_hand\n"
            "camera_matrix:\n"
            "  rows: 3\n"
            "  cols: 3\n"
            "  data: [610, 0, 320, 0, 610, 240, 0, 0, 1]\n"
            "distortion_model: plumb_bob\n"
            "distortion_coefficients:\n"
            "  rows: 1\n"
            "  cols: 5\n"
            "  data: [-0.12, 0.05, 0, 0, 0]\n"
            "rectification_matrix:\n"
            "  rows: 3\n"
            "  cols: 3\n"
            "  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
            "projection_matrix:\n"
            "  rows: 3\n"
            "  cols: 4\n"
            "  data: [610, 0, 320, 0, 0, 610, 240, 0, 0, 0, 1, 0]\n");
}

TEST_F(CalibrationFiles, RosSaveRefusesToDropAReport) {
  IntrinsicsReport report;
  report.rms_px = 0.2;
  const fs::path p = dir_ / "camera_info.yaml";
  try {
    save_intrinsics(p, sim_nominal_intrinsics(), IntrinsicsFormat::ros, report);
    FAIL() << "expected CalibrationError";
  } catch (const CalibrationError& e) {
    EXPECT_THAT(e.what(), HasSubstr("no place for the calibration report"));
  }
  EXPECT_FALSE(fs::exists(p));
}

TEST_F(CalibrationFiles, HandEyeRoundTrip) {
  std::mt19937 rng(20240514);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  HandEyeCalibration c;
  c.T_flange_camera = Eigen::Translation3d(0.061234567890123, -0.0123456789, 0.0456789012345) *
                      Eigen::AngleAxisd(2.9, Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized());
  c.method = "park";
  c.poses_used = 17;
  c.residual_mm = 1.0 / 3.0;
  c.residual_deg = 0.1 / 7.0;
  const fs::path p = dir_ / "hand_eye.yaml";
  save_hand_eye(p, c);
  const HandEyeCalibration loaded = load_hand_eye(p);
  for (int r = 0; r < 4; ++r)
    for (int col = 0; col < 4; ++col)
      EXPECT_NEAR(loaded.T_flange_camera.matrix()(r, col), c.T_flange_camera.matrix()(r, col), 1e-15)
          << r << "," << col;
  EXPECT_EQ(loaded.method, "park");
  EXPECT_EQ(loaded.poses_used, 17);
  expect_rel_near(c.residual_mm, loaded.residual_mm, "residual_mm");
  expect_rel_near(c.residual_deg, loaded.residual_deg, "residual_deg");
  EXPECT_TRUE(temporaries().empty());
}

TEST_F(CalibrationFiles, HandEyeResidualsAreOptional) {
  const fs::path p = file("he.yml",
                          "%YAML:1.0\n---\nT_flange_camera: !!opencv-matrix\n   rows: 4\n   cols: 4\n   dt: d\n"
                          "   data: [ 1., 0., 0., 0.06, 0., 1., 0., 0., 0., 0., 1., 0.045, 0., 0., 0., 1. ]\n"
                          "method: nominal\nposes_used: 0\n");
  const HandEyeCalibration c = load_hand_eye(p);
  EXPECT_DOUBLE_EQ(c.T_flange_camera.translation().x(), 0.06);
  EXPECT_DOUBLE_EQ(c.T_flange_camera.translation().z(), 0.045);
  EXPECT_LT(c.residual_mm, 0);
  EXPECT_LT(c.residual_deg, 0);
}

// ---- format detection -----------------------------------------------------------------

TEST_F(CalibrationFiles, FormatIsDetectedFromContentNotSuffix) {
  const CameraIntrinsics k = awkward_intrinsics();
  // OpenCV format under a suffix cv::FileStorage would write as XML by default.
  const fs::path opencv = dir_ / "intrinsics.txt";
  save_intrinsics(opencv, k, IntrinsicsFormat::opencv);
  EXPECT_EQ(read_text(opencv).rfind("%YAML:1.0", 0), 0u);
  // ROS format under an OpenCV-looking suffix.
  const fs::path ros = dir_ / "camera_info.yml";
  save_intrinsics(ros, k, IntrinsicsFormat::ros);
  const std::string ros_text = read_text(ros);
  EXPECT_EQ(ros_text.find("%YAML"), std::string::npos);
  EXPECT_EQ(ros_text.find("!!opencv-matrix"), std::string::npos);
  expect_same_intrinsics(k, load_intrinsics(opencv));
  expect_same_intrinsics(k, load_intrinsics(ros));
}

TEST_F(CalibrationFiles, OpenCvMatricesWithoutHeaderAreStillOpenCv) {
  // A copy-paste that lost "%YAML:1.0" still has !!opencv-matrix tags; line numbers
  // must refer to the file as it is.
  const std::string text = opencv_intrinsics("-610., 0., 320., 0., 610., 240., 0., 0., 1.").substr(14);
  ASSERT_EQ(text.rfind("image_width", 0), 0u);
  const auto e = load_error(file("headless.yml", text));
  EXPECT_THAT(e.what(), HasSubstr("found -610"));
  EXPECT_EQ(e.line(), 3);  // "camera_matrix:" is the third line of this file
}

// ---- files written by other tools -----------------------------------------------------

TEST_F(CalibrationFiles, LoadsOpenCvCalibrationSampleOutput) {
  IntrinsicsReport report;
  const CameraIntrinsics k = load_intrinsics(kData / "opencv_sample_calibration.yml", &report);
  EXPECT_EQ(k.image_width_px, 640);
  EXPECT_EQ(k.image_height_px, 480);
  EXPECT_EQ(k.camera_name, "camera");  // OpenCV writes no name: the default stays
  EXPECT_DOUBLE_EQ(k.fx_px, 6.1234567890123458e+02);
  EXPECT_DOUBLE_EQ(k.fy_px, 6.1234567890123458e+02);
  EXPECT_DOUBLE_EQ(k.cx_px, 3.1987654321098768e+02);
  EXPECT_DOUBLE_EQ(k.cy_px, 2.4012345678901235e+02);
  EXPECT_EQ(k.skew, 0.0);
  EXPECT_DOUBLE_EQ(k.distortion[0], -1.1734521234567891e-01);
  EXPECT_DOUBLE_EQ(k.distortion[1], 5.2345678901234566e-02);
  EXPECT_DOUBLE_EQ(k.distortion[2], 1.2345678901234567e-04);
  EXPECT_DOUBLE_EQ(k.distortion[3], -2.3456789012345677e-04);
  EXPECT_DOUBLE_EQ(k.distortion[4], -8.7654321098765437e-03);
  EXPECT_DOUBLE_EQ(report.rms_px, 2.6171234567890123e-01);
  ASSERT_EQ(report.per_view_errors_px.size(), 3u);
  EXPECT_DOUBLE_EQ(report.per_view_errors_px[0], 0.21875);
  EXPECT_DOUBLE_EQ(report.per_view_errors_px[1], 0.3046875);
  EXPECT_DOUBLE_EQ(report.per_view_errors_px[2], 0.2578125);
  EXPECT_TRUE(report.dropped_views.empty());
}

TEST_F(CalibrationFiles, LoadsCameraCalibrationTutorialOutput) {
  IntrinsicsReport report;
  const CameraIntrinsics k = load_intrinsics(kData / "opencv_tutorial_calibration.yml", &report);
  EXPECT_EQ(k.image_width_px, 640);
  EXPECT_EQ(k.image_height_px, 480);
  EXPECT_DOUBLE_EQ(k.fx_px, 6.5746697810243404e+02);
  EXPECT_DOUBLE_EQ(k.fy_px, 6.5746697810243404e+02);
  EXPECT_DOUBLE_EQ(k.cx_px, 319.5);
  EXPECT_DOUBLE_EQ(k.cy_px, 239.5);
  EXPECT_DOUBLE_EQ(k.distortion[0], -4.1802327018241026e-01);
  EXPECT_DOUBLE_EQ(k.distortion[1], 5.0715243805833121e-01);
  EXPECT_EQ(k.distortion[2], 0.0);
  EXPECT_EQ(k.distortion[3], 0.0);
  EXPECT_DOUBLE_EQ(k.distortion[4], -5.7843596847939704e-01);
  EXPECT_DOUBLE_EQ(report.rms_px, 3.8441346462381665e-01);
}

TEST_F(CalibrationFiles, LoadsRosCameraCalibrationOutput) {
  const CameraIntrinsics k = load_intrinsics(kData / "ros_camera_calibration_ost.yaml");
  EXPECT_EQ(k.camera_name, "narrow_stereo");
  EXPECT_EQ(k.image_width_px, 1280);
  EXPECT_EQ(k.image_height_px, 720);
  EXPECT_DOUBLE_EQ(k.fx_px, 912.98451);
  EXPECT_DOUBLE_EQ(k.fy_px, 911.76281);
  EXPECT_DOUBLE_EQ(k.cx_px, 641.47312);
  EXPECT_DOUBLE_EQ(k.cy_px, 365.71906);
  EXPECT_DOUBLE_EQ(k.distortion[0], 0.101281);
  EXPECT_DOUBLE_EQ(k.distortion[1], -0.238914);
  EXPECT_DOUBLE_EQ(k.distortion[2], 0.000893);
  EXPECT_DOUBLE_EQ(k.distortion[3], -0.001024);
  EXPECT_EQ(k.distortion[4], 0.0);
}

TEST_F(CalibrationFiles, FourCoefficientsMeanK3IsZero) {
  const auto k = load_intrinsics(file("four.yml", opencv_intrinsics("610., 0., 320., 0., 610., 240., 0., 0., 1.",
                                                                     "rows: 4\n   cols: 1\n   dt: d\n   data: [ -0.1, "
                                                                     "0.02, 0.001, -0.002 ]")));
  EXPECT_EQ(k.distortion, (std::array<double, 5>{-0.1, 0.02, 0.001, -0.002, 0.0}));
}

TEST_F(CalibrationFiles, EightCoefficientsWithZeroRationalTermsLoad) {
  const auto k = load_intrinsics(
      file("eight.yml", opencv_intrinsics("610., 0., 320., 0., 610., 240., 0., 0., 1.",
                                          "rows: 8\n   cols: 1\n   dt: d\n   data: [ -0.1, 0.02, 0., 0., 0.003, 0., "
                                          "0., 0. ]")));
  EXPECT_EQ(k.distortion, (std::array<double, 5>{-0.1, 0.02, 0.0, 0.0, 0.003}));
  const auto r = load_intrinsics(
      file("rational.yaml",
           ros_intrinsics("rational_polynomial", "rows: 1\n  cols: 8\n  data: [-0.1, 0.02, 0, 0, 0.003, 0, 0, 0]")));
  EXPECT_EQ(r.distortion, (std::array<double, 5>{-0.1, 0.02, 0.0, 0.0, 0.003}));
}

// ---- malformed intrinsics: each names the file, the key and the value ------------------

TEST_F(CalibrationFiles, MissingCameraMatrix) {
  const auto p = file("no_k.yml", "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n"
                                  "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
                                  "   data: [ 0., 0., 0., 0., 0. ]\n");
  const auto e = load_error(p);
  EXPECT_THAT(e.what(), HasSubstr(p.string()));
  EXPECT_THAT(e.what(), HasSubstr("key 'camera_matrix': missing; expected the 3×3 camera matrix"));
  EXPECT_THAT(e.what(), HasSubstr("also accepted: Camera_Matrix"));
  EXPECT_EQ(e.key(), "camera_matrix");
}

TEST_F(CalibrationFiles, CameraMatrixTwoByThree) {
  const std::string text = "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n"
                           "   rows: 2\n   cols: 3\n   dt: d\n   data: [ 610., 0., 320., 0., 610., 240. ]\n"
                           "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
                           "   data: [ 0., 0., 0., 0., 0. ]\n";
  const auto e = load_error(file("k23.yml", text));
  EXPECT_THAT(e.what(), HasSubstr("key 'camera_matrix': expected a 3×3 matrix, found 2×3"));
  EXPECT_EQ(e.line(), 5);
}

TEST_F(CalibrationFiles, NegativeFocalLength) {
  const auto e = load_error(file("neg_fx.yml", opencv_intrinsics("-610., 0., 320., 0., 610., 240., 0., 0., 1.")));
  EXPECT_THAT(e.what(), HasSubstr("expected focal length fx = K(0,0) > 0 px, found -610"));
  EXPECT_EQ(e.key(), "camera_matrix");
  EXPECT_EQ(e.line(), 5);
}

TEST_F(CalibrationFiles, PrincipalPointOutsideImage) {
  const auto e = load_error(file("pp.yml", opencv_intrinsics("610., 0., 700., 0., 610., 240., 0., 0., 1.")));
  EXPECT_THAT(e.what(), HasSubstr("expected principal point cx = K(0,2) inside the image (-0.5 to 639.5 px for "
                                  "width 640), found 700"));
}

TEST_F(CalibrationFiles, CameraMatrixBottomRowNotPinhole) {
  const auto e = load_error(file("k22.yaml", ros_intrinsics("plumb_bob", "rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]",
                                                            "610, 0, 320, 0, 610, 240, 0, 0, 2")));
  EXPECT_THAT(e.what(), HasSubstr("expected a pinhole camera matrix [fx skew cx; 0 fy cy; 0 0 1], found "
                                  "[610, 0, 320; 0, 610, 240; 0, 0, 2]"));
  EXPECT_EQ(e.line(), 4);
}

TEST_F(CalibrationFiles, NanInDistortion) {
  const auto e = load_error(file("nan.yml", opencv_intrinsics("610., 0., 320., 0., 610., 240., 0., 0., 1.",
                                                               "rows: 1\n   cols: 5\n   dt: d\n"
                                                               "   data: [ -0.12, .nan, 0., 0., 0. ]")));
  EXPECT_THAT(e.what(), HasSubstr("key 'distortion_coefficients.data': element 1 (row 0, col 1) is"));
  EXPECT_THAT(e.what(), HasSubstr("nan; expected a finite number"));
  EXPECT_EQ(e.line(), 14);
}

TEST_F(CalibrationFiles, NanInRosDistortionHasItsLine) {
  const auto e = load_error(file("nan.yaml", ros_intrinsics("plumb_bob", "rows: 1\n  cols: 5\n  data: [-0.12, .nan, 0, 0, 0]")));
  EXPECT_THAT(e.what(), HasSubstr("element 1 (row 0, col 1) is nan; expected a finite number"));
  EXPECT_EQ(e.line(), 12);
}

TEST_F(CalibrationFiles, WrongDistortionCount) {
  const auto e = load_error(file("d6.yml", opencv_intrinsics("610., 0., 320., 0., 610., 240., 0., 0., 1.",
                                                              "rows: 1\n   cols: 6\n   dt: d\n"
                                                              "   data: [ -0.12, 0.05, 0., 0., 0., 0. ]")));
  EXPECT_THAT(e.what(), HasSubstr("key 'distortion_coefficients': expected 4, 5, 8, 12, 14 coefficients"));
  EXPECT_THAT(e.what(), HasSubstr("found 6"));
  const auto r = load_error(file("d4.yaml", ros_intrinsics("plumb_bob", "rows: 1\n  cols: 4\n  data: [-0.12, 0.05, 0, 0]")));
  EXPECT_THAT(r.what(), HasSubstr("expected 5 coefficients (k1 k2 p1 p2 k3 …), found 4"));
}

TEST_F(CalibrationFiles, RationalModelWithNonZeroTermsIsRefused) {
  const auto e = load_error(file("d8.yml", opencv_intrinsics("610., 0., 320., 0., 610., 240., 0., 0., 1.",
                                                              "rows: 1\n   cols: 8\n   dt: d\n"
                                                              "   data: [ -0.12, 0.05, 0., 0., 0., 0.01, 0., 0.002 ]")));
  EXPECT_THAT(e.what(), HasSubstr("softpick's camera model has 5 coefficients"));
  EXPECT_THAT(e.what(), HasSubstr("k4 = 0.01, k6 = 0.002"));
  const auto r = load_error(file("r8.yaml", ros_intrinsics("rational_polynomial",
                                                           "rows: 1\n  cols: 8\n  data: [-0.12, 0.05, 0, 0, 0, 0, 0.5, 0]")));
  EXPECT_THAT(r.what(), HasSubstr("k5 = 0.5"));
}

TEST_F(CalibrationFiles, UnsupportedRosDistortionModel) {
  const auto e = load_error(file("fisheye.yaml", ros_intrinsics("equidistant", "rows: 1\n  cols: 4\n  data: [0.1, 0, 0, 0]")));
  EXPECT_THAT(e.what(), HasSubstr("key 'distortion_model': expected plumb_bob"));
  EXPECT_THAT(e.what(), HasSubstr("found 'equidistant'"));
  EXPECT_EQ(e.line(), 8);
}

TEST_F(CalibrationFiles, TutorialFisheyeCalibrationIsRefused) {
  const auto e = load_error(file("fisheye.yml", opencv_intrinsics("610., 0., 320., 0., 610., 240., 0., 0., 1.",
                                                                   "rows: 4\n   cols: 1\n   dt: d\n"
                                                                   "   data: [ 0.1, 0.01, 0., 0. ]\nfisheye_model: 1")));
  EXPECT_THAT(e.what(), HasSubstr("key 'fisheye_model': this is a fisheye (equidistant) calibration"));
}

TEST_F(CalibrationFiles, NonNumericStringValue) {
  const auto w = load_error(file("w.yml", opencv_intrinsics("610., 0., 320., 0., 610., 240., 0., 0., 1.",
                                                             "rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]",
                                                             "image_width: wide\n")));
  EXPECT_THAT(w.what(), HasSubstr(":3: key 'image_width': expected an integer, found 'wide'"));
  const auto d = load_error(file("d.yml", opencv_intrinsics("610., 0., 320., 0., abc, 240., 0., 0., 1.")));
  EXPECT_THAT(d.what(), HasSubstr("key 'camera_matrix.data': element 4 (row 1, col 1) is 'abc'; expected a number"));
  const auto r = load_error(file("r.yaml", ros_intrinsics("plumb_bob", "rows: 1\n  cols: 5\n  data: [-0.12, 0.05, x, 0, 0]")));
  EXPECT_THAT(r.what(), HasSubstr("element 2 (row 0, col 2) is 'x'; expected a number"));
}

TEST_F(CalibrationFiles, MissingImageWidth) {
  const auto e = load_error(file("now.yml", opencv_intrinsics("610., 0., 320., 0., 610., 240., 0., 0., 1.",
                                                               "rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]",
                                                               "")));
  EXPECT_THAT(e.what(), HasSubstr("key 'image_width': missing; expected the image width [px] as an integer"));
  const std::string ros = ros_intrinsics();
  const auto r = load_error(file("now.yaml", ros.substr(ros.find('\n') + 1)));
  EXPECT_THAT(r.what(), HasSubstr("key 'image_width': missing"));
}

TEST_F(CalibrationFiles, NegativeImageHeight) {
  std::string ros = ros_intrinsics();
  ros.replace(ros.find("image_height: 480"), 17, "image_height: -480");
  const auto e = load_error(file("h.yaml", ros));
  EXPECT_THAT(e.what(), HasSubstr(":2: key 'image_height': expected an image height of 1 to 65536 px, found -480"));
}

TEST_F(CalibrationFiles, RosYamlSyntaxError) {
  const auto p = file("syntax.yaml", "image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  data: [610, 0, 320\n");
  const auto e = load_error(p);
  EXPECT_THAT(e.what(), HasSubstr("YAML syntax error"));
  EXPECT_THAT(e.what(), HasSubstr(p.string()));
  EXPECT_GT(e.line(), 0);
}

TEST_F(CalibrationFiles, OpenCvYamlSyntaxError) {
  const auto e = load_error(file("syntax.yml", "%YAML:1.0\n---\nimage_width: 640\n  image_height: : 480\n"));
  EXPECT_THAT(e.what(), HasSubstr("not valid OpenCV FileStorage YAML"));
  EXPECT_EQ(e.line(), 4);
}

TEST_F(CalibrationFiles, EmptyFile) {
  EXPECT_THAT(load_error(file("empty.yaml", "")).what(), HasSubstr("file is empty"));
  EXPECT_THAT(load_error(file("blank.yml", "\n  \n")).what(), HasSubstr("file is empty"));
  EXPECT_THAT(load_error(file("header_only.yml", "%YAML:1.0\n---\n")).what(), HasSubstr("holds no keys"));
  EXPECT_THAT(hand_eye_error(file("empty_he.yml", "")).what(), HasSubstr("file is empty"));
}

TEST_F(CalibrationFiles, NonexistentFile) {
  const fs::path p = dir_ / "nope" / "intrinsics.yaml";
  EXPECT_THAT(load_error(p).what(), HasSubstr(p.string() + ": file does not exist"));
  EXPECT_THAT(hand_eye_error(p).what(), HasSubstr("file does not exist"));
  EXPECT_THAT(load_error(dir_).what(), HasSubstr("is a folder"));
}

TEST_F(CalibrationFiles, RosTopLevelNotAMap) {
  EXPECT_THAT(load_error(file("list.yaml", "- 1\n- 2\n")).what(),
              HasSubstr("expected a map of camera_info keys (image_width, camera_matrix, …), found a sequence of 2 items"));
}

TEST_F(CalibrationFiles, NotACalibrationFileAtAll) {
  EXPECT_THAT(load_error(file("notes.txt", "just some words\n")).what(),
              HasSubstr("expected a map of camera_info keys (image_width, camera_matrix, …), found 'just some words'"));
  // A long scalar (an image given by mistake) is cut short in the message.
  const auto e = load_error(file("long.txt", std::string(5000, 'x')));
  EXPECT_THAT(e.what(), HasSubstr("(5000 characters)"));
  EXPECT_LT(std::string(e.what()).size(), 300u);
}

TEST_F(CalibrationFiles, RosDataCountMismatch) {
  const auto e = load_error(file("k8.yaml", ros_intrinsics("plumb_bob", "rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]",
                                                           "610, 0, 320, 0, 610, 240, 0, 0")));
  EXPECT_THAT(e.what(), HasSubstr("key 'camera_matrix.data': expected rows × cols = 3 × 3 = 9 numbers, found 8"));
}

TEST_F(CalibrationFiles, MultiChannelMatrixIsRefused) {
  std::string text = opencv_intrinsics();
  text.replace(text.find("dt: d"), 5, "dt: \"2d\"");
  EXPECT_THAT(load_error(file("2d.yml", text)).what(),
              HasSubstr("key 'camera_matrix.dt': expected a one-channel element type (d, f, i…), found '2d'"));
}

// ---- malformed hand-eye ---------------------------------------------------------------

TEST_F(CalibrationFiles, HandEyeNotRigid) {
  const auto e = hand_eye_error(file("he_scaled.yml", hand_eye_text("1.1, 0., 0., 0.06, 0., 1., 0., 0., 0., 0., 1., "
                                                                     "0.045, 0., 0., 0., 1.")));
  EXPECT_THAT(e.what(), HasSubstr("key 'T_flange_camera': rotation part is not orthonormal (not rigid)"));
  EXPECT_EQ(e.line(), 3);
}

TEST_F(CalibrationFiles, HandEyeReflection) {
  const auto e = hand_eye_error(file("he_mirror.yml", hand_eye_text("1., 0., 0., 0.06, 0., 1., 0., 0., 0., 0., -1., "
                                                                     "0.045, 0., 0., 0., 1.")));
  EXPECT_THAT(e.what(), HasSubstr("determinant -1, expected +1"));
}

TEST_F(CalibrationFiles, HandEyeLastRowWrong) {
  const auto e = hand_eye_error(file("he_row.yml", hand_eye_text("1., 0., 0., 0.06, 0., 1., 0., 0., 0., 0., 1., "
                                                                  "0.045, 0., 0., 1., 1.")));
  EXPECT_THAT(e.what(), HasSubstr("expected last row 0 0 0 1 of a rigid transform, found 0 0 1 1"));
}

TEST_F(CalibrationFiles, HandEyeThreeByThree) {
  const auto e = hand_eye_error(file("he33.yml", "%YAML:1.0\n---\nT_flange_camera: !!opencv-matrix\n   rows: 3\n"
                                                 "   cols: 3\n   dt: d\n   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]\n"
                                                 "method: tsai\nposes_used: 3\n"));
  EXPECT_THAT(e.what(), HasSubstr("key 'T_flange_camera': expected a 4×4 homogeneous transform, found 3×3"));
}

TEST_F(CalibrationFiles, HandEyeTranslationInMillimetres) {
  const auto e = hand_eye_error(file("he_mm.yml", hand_eye_text("1., 0., 0., 1000., 0., 1., 0., 0., 0., 0., 1., "
                                                                 "45., 0., 0., 0., 1.")));
  EXPECT_THAT(e.what(), HasSubstr("translation (1000, 0, 45) m is 1001.01 m from the flange, expected < 1 m"));
}

TEST_F(CalibrationFiles, HandEyeMissingMethodAndBadPoses) {
  std::string text = hand_eye_text("1., 0., 0., 0.06, 0., 1., 0., 0., 0., 0., 1., 0.045, 0., 0., 0., 1.");
  std::string no_method = text;
  no_method.replace(no_method.find("method: tsai\n"), 13, "");
  EXPECT_THAT(hand_eye_error(file("he_nm.yml", no_method)).what(), HasSubstr("key 'method': missing"));
  std::string bad_poses = text;
  bad_poses.replace(bad_poses.find("poses_used: 12"), 14, "poses_used: many");
  EXPECT_THAT(hand_eye_error(file("he_np.yml", bad_poses)).what(),
              HasSubstr("key 'poses_used': expected an integer, found 'many'"));
  std::string nan_residual = text;
  nan_residual.replace(nan_residual.find("residual_mm: 0.8"), 16, "residual_mm: .nan");
  EXPECT_THAT(hand_eye_error(file("he_nr.yml", nan_residual)).what(),
              HasSubstr("key 'residual_mm': expected a finite number, found"));
}

TEST_F(CalibrationFiles, SaveRefusesInvalidCalibrations) {
  CameraIntrinsics k = sim_nominal_intrinsics();
  k.fy_px = std::nan("");
  EXPECT_THROW(save_intrinsics(dir_ / "k.yaml", k), CalibrationError);
  HandEyeCalibration c = sim_nominal_hand_eye();
  c.T_flange_camera.translation().x() = 60.0;  // mm where m was meant
  EXPECT_THROW(save_hand_eye(dir_ / "he.yaml", c), CalibrationError);
  EXPECT_FALSE(fs::exists(dir_ / "k.yaml"));
  EXPECT_FALSE(fs::exists(dir_ / "he.yaml"));
}

TEST(ValidateIntrinsics, NamesTheFileAndTheValue) {
  EXPECT_NO_THROW(validate_intrinsics(sim_nominal_intrinsics(), "sim"));
  try {
    validate_intrinsics(CameraIntrinsics{}, "calib/x.yaml");
    FAIL() << "default intrinsics have no image size";
  } catch (const CalibrationError& e) {
    EXPECT_STREQ(e.what(), "calib/x.yaml: key 'image_width': expected an image width of 1 to 65536 px, found 0");
  }
  CameraIntrinsics k = sim_nominal_intrinsics();
  k.cy_px = -3;
  try {
    validate_intrinsics(k, "calib/x.yaml");
    FAIL() << "cy outside the image";
  } catch (const CalibrationError& e) {
    EXPECT_THAT(e.what(), HasSubstr("cy = K(1,2) inside the image (-0.5 to 479.5 px for height 480), found -3"));
  }
  k = sim_nominal_intrinsics();
  k.distortion[4] = INFINITY;
  EXPECT_THROW(validate_intrinsics(k, "f"), CalibrationError);
}

// ---- atomic replacement --------------------------------------------------------------

TEST_F(CalibrationFiles, FailedSaveLeavesTheOldFileIntact) {
  const fs::path p = dir_ / "intrinsics.yaml";
  save_intrinsics(p, sim_nominal_intrinsics());
  const std::string before = read_text(p);

  // The writer fails half-way (a partial file is on disk when it throws).
  EXPECT_THROW(replace_file_atomically(p,
                                       [](const fs::path& temp) {
                                         write_text(temp, "%YAML:1.0\n---\nimage_width: 64");
                                         throw Error("simulated failure while writing");
                                       }),
               Error);
  EXPECT_EQ(read_text(p), before);
  EXPECT_TRUE(temporaries().empty());

  // Validation refuses the new values before anything is written.
  CameraIntrinsics bad = sim_nominal_intrinsics();
  bad.fx_px = -1;
  EXPECT_THROW(save_intrinsics(p, bad), CalibrationError);
  EXPECT_EQ(read_text(p), before);
  expect_same_intrinsics(sim_nominal_intrinsics(), load_intrinsics(p));
  EXPECT_TRUE(temporaries().empty());
}

TEST_F(CalibrationFiles, FailedRenameLeavesNoTemporary) {
  // The destination is a non-empty folder: the new file is written, then the
  // rename fails; what was there stays and the temporary is removed.
  const fs::path p = dir_ / "taken.yaml";
  fs::create_directories(p);
  write_text(p / "keep.txt", "keep");
  EXPECT_THROW(save_intrinsics(p, sim_nominal_intrinsics()), Error);
  EXPECT_THROW(save_intrinsics(p, sim_nominal_intrinsics(), IntrinsicsFormat::ros), Error);
  EXPECT_THROW(save_hand_eye(p, sim_nominal_hand_eye()), Error);
  EXPECT_EQ(read_text(p / "keep.txt"), "keep");
  EXPECT_TRUE(temporaries().empty());
}

TEST_F(CalibrationFiles, SaveIntoMissingFolderCreatesIt) {
  const fs::path p = dir_ / "a" / "b" / "he.yaml";
  save_hand_eye(p, sim_nominal_hand_eye());
  EXPECT_EQ(load_hand_eye(p).method, "nominal");
}

// ---- the simulated cell's nominal calibration -----------------------------------------

TEST_F(CalibrationFiles, SimCalibrationFilesHoldTheNominalValues) {
  // calib/sim_intrinsics.yaml and sim_handeye.yaml are the measured calibration
  // (see calib/README.md); the nominal one is kept for tests that need a wrong one.
  const fs::path intrinsics = fs::path(SOFTPICK_SOURCE_DIR) / "calib" / "sim_nominal_intrinsics.yaml";
  const fs::path hand_eye = fs::path(SOFTPICK_SOURCE_DIR) / "calib" / "sim_nominal_handeye.yaml";
  expect_same_intrinsics(sim_nominal_intrinsics(), load_intrinsics(intrinsics));
  const HandEyeCalibration c = load_hand_eye(hand_eye);
  EXPECT_TRUE(c.T_flange_camera.isApprox(sim_nominal_hand_eye().T_flange_camera, 1e-15));
  EXPECT_EQ(c.method, "nominal");
  EXPECT_EQ(c.poses_used, 0);
  EXPECT_EQ(c.residual_mm, -1);
  EXPECT_EQ(c.residual_deg, -1);

  // They are exactly what the save functions write today.
  save_intrinsics(dir_ / "sim_intrinsics.yaml", sim_nominal_intrinsics());
  save_hand_eye(dir_ / "sim_handeye.yaml", sim_nominal_hand_eye());
  EXPECT_EQ(read_text(intrinsics), read_text(dir_ / "sim_intrinsics.yaml"));
  EXPECT_EQ(read_text(hand_eye), read_text(dir_ / "sim_handeye.yaml"));
}

TEST_F(CalibrationFiles, HandStereoSavesLoadsAndNamesTheKeyOfABadFile) {
  HandStereoCalibration c;
  c.T_gripper_rect.linear() =
      Eigen::AngleAxisd(2.9, Eigen::Vector3d(0.03, -0.99, 0.02).normalized()).toRotationMatrix();
  c.T_gripper_rect.translation() = Eigen::Vector3d(0.03, -0.01, 0.05);
  c.method = "paper";
  c.disagreement_mm = 0.4;
  save_hand_stereo(dir_ / "hs.yaml", c);
  const HandStereoCalibration back = load_hand_stereo(dir_ / "hs.yaml");
  EXPECT_TRUE(back.T_gripper_rect.isApprox(c.T_gripper_rect, 1e-12));
  EXPECT_EQ(back.method, "paper");
  EXPECT_DOUBLE_EQ(back.disagreement_mm, 0.4);
  const auto bad = file("bad.yaml", "%YAML:1.0\n---\nmethod: paper\n");
  try {
    load_hand_stereo(bad);
    FAIL() << "a file without the transform loaded";
  } catch (const CalibrationError& e) {
    EXPECT_THAT(e.what(), HasSubstr("T_gripper_rect"));
    EXPECT_THAT(e.what(), HasSubstr(bad.string()));
  }
  EXPECT_TRUE(temporaries().empty());
}

}  // namespace
}  // namespace softpick
