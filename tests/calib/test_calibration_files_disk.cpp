// Calibration writers on a failing disk: cv::FileStorage reports nothing when
// its file is cut short (a full disk at fclose), so each writer reads the file
// back before it replaces the previous calibration. A truncated or failing write
// throws an Error naming the file, and the previous calibration survives intact.
// The disk faults are simulated through the file I/O test seam.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>

#include "softpick/calib/calibration_files.hpp"
#include "softpick/core/errors.hpp"
#include "support/file_faults.hpp"
#include "support/temp_dir.hpp"
#include "support/text_files.hpp"

namespace softpick {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;

CameraIntrinsics intrinsics(double f) {
  CameraIntrinsics k;
  k.camera_name = "eye_in_hand";
  k.image_width_px = 640;
  k.image_height_px = 480;
  k.fx_px = k.fy_px = f;
  k.cx_px = 320.25;
  k.cy_px = 240.5;
  k.distortion = {-0.12, 0.05, 0.001, -0.002, 0.01};
  return k;
}

HandEyeCalibration hand_eye(double x, double residual_deg) {
  HandEyeCalibration c;
  c.T_flange_camera = Eigen::Isometry3d::Identity();
  c.T_flange_camera.translation() = Eigen::Vector3d(x, 0.001, 0.045);
  c.method = "tsai";
  c.poses_used = 12;
  c.residual_mm = 0.75;
  c.residual_deg = residual_deg;
  return c;
}

// The file cut to half its size, as a write that ran out of space leaves it.
void truncate_to_half(const fs::path& temp) { fs::resize_file(temp, fs::file_size(temp) / 2); }

// The file without its last line: a cut that still parses, so only the
// comparison with what was meant to be written can tell.
void drop_last_line(const fs::path& temp) {
  std::string text = testing::read_all(temp);
  while (!text.empty() && text.back() == '\n') text.pop_back();
  text.resize(text.rfind('\n') + 1);
  std::ofstream(temp, std::ios::binary | std::ios::trunc) << text;
}

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

bool no_temporaries(const fs::path& dir) {
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".tmp-") != std::string::npos) return false;
  return true;
}

TEST(CalibrationFilesDisk, TruncatedHandEyeKeepsThePreviousCalibration) {
  testing::TempDir dir;
  const auto path = dir / "hand_eye.yaml";
  save_hand_eye(path, hand_eye(0.060, 0.25));
  const std::string before = testing::read_all(path);
  testing::ScopedFileFaults faults(testing::after_write_fault(truncate_to_half));
  const std::string msg = message_of([&] { save_hand_eye(path, hand_eye(0.070, 0.5)); });
  EXPECT_THAT(msg, HasSubstr(path.string()));
  EXPECT_THAT(msg, HasSubstr("does not read back"));
  EXPECT_EQ(testing::read_all(path), before);
  EXPECT_NEAR(load_hand_eye(path).T_flange_camera.translation().x(), 0.060, 1e-15);
  EXPECT_TRUE(no_temporaries(dir.path()));
}

TEST(CalibrationFilesDisk, HandEyeMissingItsLastKeyIsRefused) {
  // residual_deg is optional when reading, so the cut file parses: the writer
  // must compare what it reads with what it wrote.
  testing::TempDir dir;
  const auto path = dir / "hand_eye.yaml";
  save_hand_eye(path, hand_eye(0.060, 0.25));
  const std::string before = testing::read_all(path);
  testing::ScopedFileFaults faults(testing::after_write_fault(drop_last_line));
  const std::string msg = message_of([&] { save_hand_eye(path, hand_eye(0.070, 0.5)); });
  EXPECT_THAT(msg, HasSubstr(path.string()));
  EXPECT_THAT(msg, HasSubstr("residual_deg"));
  EXPECT_EQ(testing::read_all(path), before);
}

TEST(CalibrationFilesDisk, TruncatedIntrinsicsKeepThePreviousCalibration) {
  testing::TempDir dir;
  const auto path = dir / "intrinsics.yaml";
  IntrinsicsReport report;
  report.rms_px = 0.31;
  report.per_view_errors_px = {0.2, 0.3, 0.4};
  save_intrinsics(path, intrinsics(610), IntrinsicsFormat::opencv, report);
  const std::string before = testing::read_all(path);
  for (const auto& damage : std::vector<std::function<void(const fs::path&)>>{truncate_to_half, drop_last_line}) {
    testing::ScopedFileFaults faults(testing::after_write_fault(damage));
    const std::string msg =
        message_of([&] { save_intrinsics(path, intrinsics(700), IntrinsicsFormat::opencv, report); });
    EXPECT_THAT(msg, HasSubstr(path.string()));
    EXPECT_EQ(testing::read_all(path), before);
    EXPECT_DOUBLE_EQ(load_intrinsics(path).fx_px, 610);
  }
  EXPECT_TRUE(no_temporaries(dir.path()));
}

TEST(CalibrationFilesDisk, TruncatedHandStereoKeepsThePreviousCalibration) {
  testing::TempDir dir;
  const auto path = dir / "hand_stereo.yaml";
  HandStereoCalibration c;
  c.T_gripper_rect.translation() = Eigen::Vector3d(0.01, 0.02, 0.03);
  c.method = "paper";
  c.disagreement_mm = 0.4;
  c.disagreement_deg = 0.1;
  save_hand_stereo(path, c);
  const std::string before = testing::read_all(path);
  HandStereoCalibration next = c;
  next.T_gripper_rect.translation().x() = 0.05;
  for (const auto& damage : std::vector<std::function<void(const fs::path&)>>{truncate_to_half, drop_last_line}) {
    testing::ScopedFileFaults faults(testing::after_write_fault(damage));
    EXPECT_THAT(message_of([&] { save_hand_stereo(path, next); }), HasSubstr(path.string()));
    EXPECT_EQ(testing::read_all(path), before);
  }
}

TEST(CalibrationFilesDisk, FailingFsyncKeepsThePreviousCalibration) {
  testing::TempDir dir;
  const auto path = dir / "hand_eye.yaml";
  save_hand_eye(path, hand_eye(0.060, 0.25));
  const std::string before = testing::read_all(path);
  testing::ScopedFileFaults faults(testing::fsync_fault([](int) {
    errno = ENOSPC;
    return -1;
  }));
  const std::string msg = message_of([&] { save_hand_eye(path, hand_eye(0.070, 0.5)); });
  EXPECT_THAT(msg, HasSubstr(path.string()));
  EXPECT_THAT(msg, HasSubstr(std::strerror(ENOSPC)));
  EXPECT_EQ(testing::read_all(path), before);
  EXPECT_TRUE(no_temporaries(dir.path()));
}

TEST(CalibrationFilesDisk, VerifiedWritesStillRoundTrip) {
  testing::TempDir dir;
  const auto path = dir / "hand_eye.yaml";
  save_hand_eye(path, hand_eye(0.060, 0.25));
  save_hand_eye(path, hand_eye(0.070, 0.5));
  EXPECT_NEAR(load_hand_eye(path).residual_deg, 0.5, 1e-15);
  save_intrinsics(path.parent_path() / "k.yaml", intrinsics(610));
  EXPECT_DOUBLE_EQ(load_intrinsics(path.parent_path() / "k.yaml").fx_px, 610);
}

}  // namespace
}  // namespace softpick
