// Bad calibration inputs that docs/bad_input.md lists and no other test showed:
// a truncated or non-YAML intrinsics file, non-finite hand-eye elements, stereo
// files whose pair is swapped, vertical, non-finite or has two focal lengths,
// hand-to-stereo files of the wrong shape, and pose files that cannot be read.
// Each is refused with a CalibrationError naming the file, the key (where the
// file has keys) and what was expected.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <functional>
#include <string>

#include "softpick/calib/calibration_files.hpp"
#include "softpick/calib/pose_file.hpp"
#include "softpick/calib/stereo_calibration.hpp"
#include "softpick/core/errors.hpp"
#include "support/temp_dir.hpp"
#include "support/text_files.hpp"

namespace softpick {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::TempDir;

/// The CalibrationError `load` throws (fails the test when it throws none).
CalibrationError error_of(const std::function<void()>& load) {
  try {
    load();
  } catch (const CalibrationError& e) {
    return e;
  }
  ADD_FAILURE() << "no CalibrationError";
  return CalibrationError("", 0, "", "no error");
}

/// `e` names `file`, `key` (none when empty) and says `expected`.
void expect_names(const CalibrationError& e, const fs::path& file, const std::string& key,
                  const std::string& expected) {
  EXPECT_EQ(e.file(), file.string()) << e.what();
  EXPECT_THAT(e.what(), HasSubstr(file.string()));
  if (!key.empty()) {
    EXPECT_EQ(e.key(), key) << e.what();
    EXPECT_THAT(e.what(), HasSubstr("key '" + key + "'"));
  }
  EXPECT_THAT(e.what(), HasSubstr(expected));
}

std::string opencv_matrix(const std::string& key, int rows, int cols, const std::string& data) {
  return key + ": !!opencv-matrix\n   rows: " + std::to_string(rows) + "\n   cols: " + std::to_string(cols) +
         "\n   dt: d\n   data: [ " + data + " ]\n";
}

const std::string kIntrinsics = "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n" +
                                opencv_matrix("camera_matrix", 3, 3, "610., 0., 320., 0., 610., 240., 0., 0., 1.") +
                                opencv_matrix("distortion_coefficients", 1, 5, "-0.12, 0.05, 0., 0., 0.");

/// A stereo file holding only the pair's geometry (softpick rectifies it itself):
/// two 600 px cameras, the right one `t` from the left (p_right = R p_left + T).
std::string stereo_text(const std::string& r = "1., 0., 0., 0., 1., 0., 0., 0., 1.",
                        const std::string& t = "-0.06, 0., 0.", int t_rows = 3) {
  const std::string k = "600., 0., 320., 0., 600., 240., 0., 0., 1.";
  const std::string d = "0., 0., 0., 0., 0.";
  return "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n" + opencv_matrix("left_camera_matrix", 3, 3, k) +
         opencv_matrix("left_distortion_coefficients", 5, 1, d) + opencv_matrix("right_camera_matrix", 3, 3, k) +
         opencv_matrix("right_distortion_coefficients", 5, 1, d) + opencv_matrix("R", 3, 3, r) +
         opencv_matrix("T", t_rows, 1, t);
}

std::string rectification(const std::string& p2) {
  const std::string eye = "1., 0., 0., 0., 1., 0., 0., 0., 1.";
  return opencv_matrix("R1", 3, 3, eye) + opencv_matrix("R2", 3, 3, eye) +
         opencv_matrix("P1", 3, 4, "600., 0., 320., 0., 0., 600., 240., 0., 0., 0., 1., 0.") +
         opencv_matrix("P2", 3, 4, p2);
}

std::string hand_matrix_file(const std::string& key, int rows, int cols, const std::string& data,
                             const std::string& rest) {
  return "%YAML:1.0\n---\n" + opencv_matrix(key, rows, cols, data) + rest;
}

// ---- intrinsics ------------------------------------------------------------------------

TEST(BadInputCalibration, IntrinsicsCutShortNamesTheMissingKey) {
  TempDir dir;
  // A copy that stopped after the camera matrix: the distortion is missing.
  const std::string cut = kIntrinsics.substr(0, kIntrinsics.find("distortion_coefficients"));
  const auto path = dir.write("cut.yml", cut);
  expect_names(error_of([&] { (void)load_intrinsics(path); }), path, "distortion_coefficients", "missing");
  // A copy cut inside the matrix's data: not parseable any more.
  const auto mid = dir.write("mid.yml", kIntrinsics.substr(0, kIntrinsics.find("240.")));
  const CalibrationError e = error_of([&] { (void)load_intrinsics(mid); });
  EXPECT_EQ(e.file(), mid.string());
  EXPECT_THAT(e.what(), HasSubstr("not valid OpenCV FileStorage YAML"));
}

TEST(BadInputCalibration, IntrinsicsGivenAnImageIsAYamlErrorNamingTheFile) {
  TempDir dir;
  // The start of a real PNG under a calibration file's name.
  const std::string png = testing::read_all(testing::source_dir() / "tests/data/sample_belt.png").substr(0, 600);
  ASSERT_EQ(png.substr(1, 3), "PNG");
  const auto path = dir.write("intrinsics.yaml", png);
  const CalibrationError e = error_of([&] { (void)load_intrinsics(path); });
  EXPECT_EQ(e.file(), path.string());
  EXPECT_THAT(e.what(), HasSubstr(path.string() + ":"));
  EXPECT_THAT(e.what(), HasSubstr("YAML syntax error"));
  EXPECT_GT(e.line(), 0) << e.what();
  EXPECT_LT(std::string(e.what()).size(), 300u) << "the bytes are not quoted whole";
}

// ---- hand-eye ----------------------------------------------------------------------------

TEST(BadInputCalibration, HandEyeNonFiniteElementNamesTheElement) {
  TempDir dir;
  const auto path = dir.write(
      "he.yml", hand_matrix_file("T_flange_camera", 4, 4, "1., 0., 0., .nan, 0., 1., 0., 0., 0., 0., 1., 0.045, 0., 0., 0., 1.",
                                 "method: tsai\nposes_used: 12\n"));
  // OpenCV may read ".nan" as -nan: the sign is not part of the message checked.
  const CalibrationError e = error_of([&] { (void)load_hand_eye(path); });
  expect_names(e, path, "T_flange_camera.data", "element 3 (row 0, col 3) is ");
  EXPECT_THAT(e.what(), HasSubstr("nan; expected a finite number"));
}

TEST(BadInputCalibration, HandEyeGivenAFolderOrAnEmptyFile) {
  TempDir dir;
  fs::create_directories(dir / "hand_eye.yaml");
  expect_names(error_of([&] { (void)load_hand_eye(dir / "hand_eye.yaml"); }), dir / "hand_eye.yaml", "",
               "is a folder, expected a calibration file");
  const auto blank = dir.write("blank.yaml", "\n \n");
  expect_names(error_of([&] { (void)load_hand_eye(blank); }), blank, "", "file is empty");
}

// ---- stereo ------------------------------------------------------------------------------

TEST(BadInputCalibration, StereoPairOnlyFileLoads) {
  // The fixture the stereo cases below break: valid as it is.
  TempDir dir;
  const StereoCalibrationFile f = load_stereo_calibration(dir.write("stereo.yaml", stereo_text()));
  EXPECT_NEAR(f.baseline_m, 0.06, 1e-9);
  EXPECT_NEAR(f.focal_px, 600, 1e-6);
}

TEST(BadInputCalibration, StereoNonFiniteRotationNamesTheElement) {
  TempDir dir;
  const auto path = dir.write("stereo.yaml", stereo_text("1., 0., 0., 0., .nan, 0., 0., 0., 1."));
  const CalibrationError e = error_of([&] { (void)load_stereo_calibration(path); });
  expect_names(e, path, "R.data", "element 4 (row 1, col 1) is ");
  EXPECT_THAT(e.what(), HasSubstr("nan; expected a finite number"));
}

TEST(BadInputCalibration, StereoTranslationOfTwoValues) {
  TempDir dir;
  const auto path = dir.write("stereo.yaml", stereo_text("1., 0., 0., 0., 1., 0., 0., 0., 1.", "-0.06, 0.", 2));
  expect_names(error_of([&] { (void)load_stereo_calibration(path); }), path, "T",
               "expected 3 values (a 3×1 matrix), found 2");
}

TEST(BadInputCalibration, StereoSwappedCamerasAreRefused) {
  TempDir dir;
  const auto path = dir.write("stereo.yaml", stereo_text("1., 0., 0., 0., 1., 0., 0., 0., 1.", "0.06, 0., 0."));
  expect_names(error_of([&] { (void)load_stereo_calibration(path); }), path, "P2", "swap the two cameras");
}

TEST(BadInputCalibration, StereoVerticalPairIsRefused) {
  TempDir dir;
  const auto path = dir.write("stereo.yaml", stereo_text("1., 0., 0., 0., 1., 0., 0., 0., 1.", "0., -0.06, 0."));
  expect_names(error_of([&] { (void)load_stereo_calibration(path); }), path, "P2",
               "the monitor needs the cameras side by side");
}

TEST(BadInputCalibration, StereoTwoFocalLengthsAreRefused) {
  TempDir dir;
  const auto path =
      dir.write("stereo.yaml", stereo_text() + rectification("610., 0., 320., -36., 0., 610., 240., 0., 0., 0., 1., 0."));
  expect_names(error_of([&] { (void)load_stereo_calibration(path); }), path, "P1",
               "expected one focal length in P1 and P2 (rectified images), found 600, 600 and 610");
}

TEST(BadInputCalibration, StereoRectificationOfTheWrongShape) {
  TempDir dir;
  const auto path = dir.write("stereo.yaml", stereo_text() + opencv_matrix("R1", 3, 3, "1., 0., 0., 0., 1., 0., 0., 0., 1.") +
                                                 opencv_matrix("R2", 3, 3, "1., 0., 0., 0., 1., 0., 0., 0., 1.") +
                                                 opencv_matrix("P1", 3, 3, "600., 0., 320., 0., 600., 240., 0., 0., 1.") +
                                                 opencv_matrix("P2", 3, 4, "600., 0., 320., -36., 0., 600., 240., 0., 0., 0., 1., 0."));
  expect_names(error_of([&] { (void)load_stereo_calibration(path); }), path, "P1", "expected a 3×4 matrix, found 3×3");
}

// ---- hand-to-stereo ----------------------------------------------------------------------

TEST(BadInputCalibration, HandStereoOfTheWrongShapeOrMissing) {
  TempDir dir;
  const auto path = dir.write(
      "hs.yaml", hand_matrix_file("T_gripper_rect", 3, 3, "1., 0., 0., 0., 1., 0., 0., 0., 1.", "method: paper\n"));
  expect_names(error_of([&] { (void)load_hand_stereo(path); }), path, "T_gripper_rect",
               "expected a 4×4 homogeneous transform, found 3×3");
  const auto scaled = dir.write(
      "scaled.yaml", hand_matrix_file("T_gripper_rect", 4, 4, "2., 0., 0., 0.03, 0., 1., 0., 0., 0., 0., 1., 0.05, 0., 0., 0., 1.",
                                      "method: paper\n"));
  expect_names(error_of([&] { (void)load_hand_stereo(scaled); }), scaled, "T_gripper_rect", "not orthonormal");
  expect_names(error_of([&] { (void)load_hand_stereo(dir / "none.yaml"); }), dir / "none.yaml", "", "file does not exist");
}

// ---- robot pose files ---------------------------------------------------------------------

TEST(BadInputCalibration, PoseFileThatCannotBeReadIsNamed) {
  TempDir dir;
  expect_names(error_of([&] { (void)load_pose_file(dir / "poses.txt"); }), dir / "poses.txt", "",
               "cannot open the pose file");
  const auto empty = dir.write("empty.txt", "");
  expect_names(error_of([&] { (void)load_pose_file(empty); }), empty, "",
               "the pose file must declare its units before the first pose: add '# units: m'");
}

// DEFECT (docs/bad_input.md, "Known defects"): a folder given as the pose file
// opens as an empty file, and the message asks for a '# units: m' header instead
// of saying it is a folder. Enable once load_pose_file checks for a folder.
TEST(BadInputCalibration, PoseFileGivenAFolderSaysItIsAFolder) {
  TempDir dir;
  std::filesystem::create_directories(dir / "poses.txt");
  expect_names(error_of([&] { (void)load_pose_file(dir / "poses.txt"); }), dir / "poses.txt", "", "folder");
}

}  // namespace
}  // namespace softpick
