// The calibration files: byte 0 picks the loader, the rest is the file.
//   0 intrinsics (OpenCV FileStorage YAML/XML or ROS camera_info YAML, detected
//     from the content), with the report
//   1 hand-eye (T_flange_camera, method, poses_used, residuals)
//   2 stereo calibration (calib/stereo_file.cpp)
//   3 hand-stereo (T_gripper_rect, method)
// Expected outcome for bad input: CalibrationError naming the file and key. A raw
// cv::Exception or YAML::Exception escaping is a finding.
#include "fuzz_support.hpp"
#include "softpick/calib/calibration_files.hpp"
#include "softpick/calib/stereo_calibration.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const auto path = softpick::fuzz::write_file("calibration.yaml", data + 1, size - 1);
  softpick::fuzz::guard([&] {
    switch (data[0] & 3) {
      case 0: {
        softpick::IntrinsicsReport report;
        (void)softpick::load_intrinsics(path, &report);
        break;
      }
      case 1: (void)softpick::load_hand_eye(path); break;
      case 2: (void)softpick::load_stereo_calibration(path); break;
      case 3: (void)softpick::load_hand_stereo(path); break;
    }
  });
  return 0;
}
