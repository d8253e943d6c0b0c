// softpick calibrate hand-stereo: where the monitor's stereo pair sits in the
// gripper, from one pair of images of the 4 × 3 pattern lying in the palm (the
// paper's section III.A), with the general solution (PnP) beside it.
#include <fmt/format.h>

#include <iostream>
#include <opencv2/imgcodecs.hpp>

#include "cli/cmd_calibrate_common.hpp"
#include "cli/pixel_region.hpp"
#include "softpick/calib/calibration_files.hpp"
#include "softpick/core/errors.hpp"
#include "softpick/core/pose.hpp"
#include "softpick/monitor/hand_stereo_calibration.hpp"

namespace softpick::cli {
namespace {

cv::Mat read_image(const std::string& path, const char* option) {
  if (path.empty()) throw InputError(fmt::format("{} is required: an image of the pattern", option));
  const cv::Mat m = cv::imread(path, cv::IMREAD_COLOR);
  if (m.empty()) throw InputError(fmt::format("{} '{}': not a readable image", option, path));
  return m;
}

double degrees_between(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return rotation_angle_between_rad(a.linear(), b.linear()) * 180.0 / M_PI;
}

}  // namespace

int run_calibrate_hand_stereo(const HandStereoCliOptions& o) {
  if (o.out.empty()) throw InputError("--out is required: the hand-to-stereo file to write");
  const cv::Mat left = read_image(o.left, "--left"), right = read_image(o.right, "--right");
  if (left.size() != right.size())
    throw InputError(fmt::format("--left is {}x{} px but --right is {}x{} px", left.cols, left.rows, right.cols,
                                 right.rows));
  monitor::StereoRectifier rectifier;
  if (!o.stereo.empty() && o.rectified) throw InputError("give either --stereo FILE or --rectified, not both");
  if (!o.stereo.empty()) {
    rectifier = monitor::load_stereo_rectifier(o.stereo);
  } else if (o.rectified) {
    if (!(o.focal_px > 0) || !(o.baseline_m > 0))
      throw InputError("--rectified needs --focal-px and --baseline-m (both > 0)");
    rectifier = monitor::rectified_input(o.focal_px, o.baseline_m, left.size(), o.cx_offset_px);
  } else {
    throw InputError("the pair's geometry is missing: give --stereo FILE (softpick calibrate stereo) or --rectified "
                     "--focal-px F --baseline-m B");
  }
  cv::Mat left_rect, right_rect;
  rectifier.rectify(left, right, left_rect, right_rect);
  const cv::Rect whole(0, 0, left_rect.cols, left_rect.rows);
  const cv::Rect left_roi = parse_pixel_region(o.left_roi, "--left-roi") & whole;
  const cv::Rect right_roi = parse_pixel_region(o.right_roi, "--right-roi") & whole;

  monitor::HandPattern pattern;
  pattern.square_mm = o.square_mm;
  pattern.thickness_mm = o.thickness_mm;
  if (!o.palm_pose.empty()) pattern.T_gripper_palm = isometry_from_ur_pose(parse_ur_pose(o.palm_pose));
  const monitor::HandStereoCalibration c =
      monitor::calibrate_hand_to_stereo(left_rect, right_rect, left_roi, right_roi, rectifier.geometry, pattern);

  std::cout << "six black-square centres found in both images";
  if (c.perspective_correction_px > 0)
    std::cout << fmt::format(" (perspective correction up to {:.2f} px)", c.perspective_correction_px);
  std::cout << "\n";
  auto print = [](const char* name, const Eigen::Isometry3d& T) {
    std::cout << fmt::format("  {:<28} T_gripper_rect = {}\n", name, format_ur_pose(ur_pose_from_isometry(T)));
  };
  print("paper (section III.A, Eq. 8)", c.T_gripper_rect_paper);
  print("general (PnP on the pair)", c.T_gripper_rect_general);
  std::cout << fmt::format("  the two differ by {:.2f} mm and {:.2f}°; PnP reprojection RMS {:.3f} px\n",
                           c.disagreement_mm, c.disagreement_deg, c.general_rms_px);
  if (!o.expected.empty()) {
    const auto expected = isometry_from_ur_pose(parse_ur_pose(o.expected));
    for (const auto& [name, T] : {std::pair{"paper", c.T_gripper_rect_paper}, std::pair{"general", c.T_gripper_rect_general}})
      std::cout << fmt::format("  {} vs --expected: {:.2f} mm, {:.2f}°\n", name,
                               1e3 * (T.translation() - expected.translation()).norm(), degrees_between(T, expected));
  }
  HandStereoCalibration file;
  file.method = o.method;
  file.T_gripper_rect = o.method == "pnp" ? c.T_gripper_rect_general : c.T_gripper_rect_paper;
  file.disagreement_mm = c.disagreement_mm;
  file.disagreement_deg = c.disagreement_deg;
  save_hand_stereo(o.out, file);
  std::cout << fmt::format("saved the {} solution to {}\n", o.method, o.out);
  return 0;
}

}  // namespace softpick::cli
