// Inputs found by fuzzing the calibration loaders (tests/fuzz/targets/fuzz_calibration.cpp):
// each must be rejected with a CalibrationError naming the file, never let another
// exception type escape or crash. The bytes are embedded as the fuzzer produced them
// (minimised).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <functional>
#include <string>

#include "softpick/calib/calibration_files.hpp"
#include "softpick/calib/stereo_calibration.hpp"
#include "softpick/core/errors.hpp"
#include "support/temp_dir.hpp"

using ::testing::HasSubstr;

namespace {

// An empty key inside a map of an OpenCV FileStorage file: OpenCV 4.6's parser
// throws std::length_error (a string of negative length) instead of cv::Exception,
// and it escaped every OpenCV-format loader.
constexpr const char* kEmptyKey =
    "%YAML:1.0\n"
    "---\n"
    "image_width: 320\n"
    "m:\n"
    "   rows: 3\n"
    "   : x\n";

void expect_calibration_error(const std::function<void(const std::filesystem::path&)>& load) {
  softpick::testing::TempDir dir;
  const auto path = dir.write("calibration.yaml", kEmptyKey);
  try {
    load(path);
    FAIL() << "expected a CalibrationError";
  } catch (const softpick::CalibrationError& e) {
    EXPECT_THAT(e.what(), HasSubstr("calibration.yaml"));
    EXPECT_THAT(e.what(), HasSubstr("not valid OpenCV FileStorage YAML"));
  }
}

TEST(FuzzRegressionCalibration, OpenCvEmptyKeyIntrinsics) {
  expect_calibration_error([](const auto& p) { (void)softpick::load_intrinsics(p); });
}

TEST(FuzzRegressionCalibration, OpenCvEmptyKeyHandEye) {
  expect_calibration_error([](const auto& p) { (void)softpick::load_hand_eye(p); });
}

TEST(FuzzRegressionCalibration, OpenCvEmptyKeyStereo) {
  expect_calibration_error([](const auto& p) { (void)softpick::load_stereo_calibration(p); });
}

TEST(FuzzRegressionCalibration, OpenCvEmptyKeyHandStereo) {
  expect_calibration_error([](const auto& p) { (void)softpick::load_hand_stereo(p); });
}

}  // namespace
