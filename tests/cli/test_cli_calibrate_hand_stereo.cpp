// `softpick calibrate hand-stereo` as a user runs it: one rendered pair of the
// 4 × 3 pattern lying in the palm at a known pose (already rectified, so
// --rectified with the pair's focal length and baseline), the palm's place in the
// gripper from its drawing; the saved T_gripper_rect is within 1 mm and 0.5° of
// the truth, and missing or contradictory geometry is a clear error.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <algorithm>
#include <opencv2/imgcodecs.hpp>

#include "softpick/calib/calibration_files.hpp"
#include "softpick/core/pose.hpp"
#include "support/hand_pattern_render.hpp"
#include "support/run_command.hpp"
#include "support/temp_dir.hpp"

using ::testing::HasSubstr;
using namespace softpick;
using namespace softpick::testing;

namespace {

constexpr double kDeg = M_PI / 180;
const UrPose kPalmInGripper{0.004, -0.003, 0.095, 0.2, 2.9, 0.4};

struct Rendered {
  TempDir dir;
  Eigen::Isometry3d truth;  ///< T_gripper_rect
  std::string left_roi, right_roi;  ///< the pattern's regions, as a user would drag them
};

std::string region(const cv::Rect& r) { return fmt::format("{},{},{},{}", r.x, r.y, r.width, r.height); }

/// The pattern 0.24 m in front of the pair, spun 40° and tilted 15°/−10°.
std::unique_ptr<Rendered> render_pair() {
  auto r = std::make_unique<Rendered>();
  HandPatternSceneParams p;
  p.square_m = 0.010;
  p.thickness_m = 0.004;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(15 * kDeg, Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(-10 * kDeg, Eigen::Vector3d::UnitY()))
                   .toRotationMatrix() *
               Eigen::Vector3d(1, -1, -1).asDiagonal() *
               Eigen::AngleAxisd(40 * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.03, 0.005, 0.24);
  p.T_rect_pattern = T;
  const HandPatternImages images = render_hand_pattern(p);
  r->left_roi = region(images.left_roi);
  r->right_roi = region(images.right_roi);
  cv::imwrite((r->dir / "left.png").string(), images.left);
  cv::imwrite((r->dir / "right.png").string(), images.right);
  // The pattern frame sits thickness above the palm, along the palm's z.
  const Eigen::Isometry3d T_gripper_pattern =
      isometry_from_ur_pose(kPalmInGripper) * Eigen::Translation3d(0, 0, p.thickness_m);
  r->truth = T_gripper_pattern * T.inverse();
  return r;
}

std::vector<std::string> command(const Rendered& r, std::vector<std::string> extra) {
  std::vector<std::string> argv{softpick_cli(), "calibrate", "hand-stereo", "--left", (r.dir / "left.png").string(),
                                "--right", (r.dir / "right.png").string(), "--out", (r.dir / "hand_stereo.yaml").string(),
                                "--left-roi", r.left_roi, "--right-roi", r.right_roi};
  argv.insert(argv.end(), extra.begin(), extra.end());
  return argv;
}

TEST(CliCalibrateHandStereo, SavesTheGripperToStereoTransformWithinAMillimetreAndHalfADegree) {
  const auto r = render_pair();
  for (const char* method : {"paper", "pnp"}) {
    const auto res = run_command(command(*r, {"--rectified", "--focal-px", "560", "--baseline-m", "0.06",
                                              "--palm-pose", format_ur_pose(kPalmInGripper), "--method", method}),
                                 60);
    ASSERT_EQ(res.exit_code, 0) << res.out << res.err;
    EXPECT_THAT(res.out, HasSubstr("paper (section III.A, Eq. 8)"));
    EXPECT_THAT(res.out, HasSubstr("the two differ by"));
    const HandStereoCalibration c = load_hand_stereo(r->dir / "hand_stereo.yaml");
    EXPECT_EQ(c.method, method);
    const double mm = 1e3 * (c.T_gripper_rect.translation() - r->truth.translation()).norm();
    const double deg = rotation_angle_between_rad(c.T_gripper_rect.linear(), r->truth.linear()) / kDeg;
    RecordProperty(std::string(method) + "_error", std::to_string(mm) + " mm " + std::to_string(deg) + " deg");
    EXPECT_LT(mm, 1.0) << method;
    EXPECT_LT(deg, 0.5) << method;
    EXPECT_GE(c.disagreement_mm, 0);
  }
}

TEST(CliCalibrateHandStereo, MissingOrContradictoryGeometryIsAClearError) {
  const auto r = render_pair();
  const auto none = run_command(command(*r, {}), 30);
  EXPECT_NE(none.exit_code, 0);
  EXPECT_THAT(none.err, HasSubstr("give --stereo FILE"));
  const auto both = run_command(command(*r, {"--rectified", "--focal-px", "560", "--baseline-m", "0.06", "--stereo",
                                             (r->dir / "stereo.yaml").string()}),
                                30);
  EXPECT_NE(both.exit_code, 0);
  EXPECT_THAT(both.err, HasSubstr("not both"));
  auto bad_roi = command(*r, {"--rectified", "--focal-px", "560", "--baseline-m", "0.06"});
  std::replace(bad_roi.begin(), bad_roi.end(), r->left_roi, std::string("10,10,0,5"));
  const auto roi = run_command(bad_roi, 30);
  EXPECT_NE(roi.exit_code, 0);
  EXPECT_THAT(roi.err, HasSubstr("--left-roi '10,10,0,5'"));
  EXPECT_FALSE(std::filesystem::exists(r->dir / "hand_stereo.yaml")) << "nothing written on an error";
}

}  // namespace
