// Hand–eye calibration compared with OpenCV's own functions stage by stage, on the
// same inputs: rendered board images with sensor noise, flange poses through a pose
// file, the intrinsics, the board poses, and each method's closed form. A wrong
// stage (corner order, pose-file reading, distortion handling, motion pairs) shows
// up here as a disagreement at that stage, not as a result off by degrees.
#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <fmt/format.h>
#include <random>

#include "softpick/calib/checkerboard.hpp"
#include "softpick/calib/hand_eye_calibration.hpp"
#include "softpick/calib/pose_file.hpp"
#include "softpick/core/pose.hpp"
#include "support/temp_dir.hpp"

namespace softpick {
namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

struct Rig {
  CameraIntrinsics k;
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();              // true T_flange_camera
  Eigen::Isometry3d T_base_target = Eigen::Isometry3d::Identity();  // true board pose
  CheckerboardSpec board;                                           // 11×8, 9.55 mm
  std::vector<Eigen::Isometry3d> T_camera_target, T_base_flange;
};

// A lens with real barrel distortion, a board 0.2–0.3 m away, and 10 stops whose
// consecutive rotations are 15°–60° (the motions OpenCV's solvers see).
Rig make_rig() {
  Rig rig;
  rig.k.image_width_px = 640;
  rig.k.image_height_px = 480;
  rig.k.fx_px = 590.0;
  rig.k.fy_px = 588.5;
  rig.k.cx_px = 322.4;
  rig.k.cy_px = 238.9;
  rig.k.distortion = {-0.18, 0.07, 0.0008, -0.0004, -0.01};
  rig.X.linear() = matrix_from_rotation_vector(Eigen::Vector3d(0.03, 0.02, -1.58));
  rig.X.translation() = Eigen::Vector3d(-0.041, 0.027, 0.052);
  rig.T_base_target.linear() = matrix_from_rotation_vector(Eigen::Vector3d(3.12, -0.04, 0.0));
  rig.T_base_target.translation() = Eigen::Vector3d(0.1, -0.45, 0.01);
  const Eigen::Vector3d centre((rig.board.cols - 1) * rig.board.square_mm * 5e-4,
                               (rig.board.rows - 1) * rig.board.square_mm * 5e-4, 0);
  const double tilts[][3] = {{18, 0, 0},    {-14, 16, 35},  {4, -20, -30}, {20, 14, 50},  {-18, -12, -10},
                             {8, 22, 40},   {-22, 4, -45},  {14, -16, 20}, {-6, 20, -25}, {22, -8, 30}};
  for (int i = 0; i < 10; ++i) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = (Eigen::AngleAxisd(tilts[i][0] / kRadToDeg, Eigen::Vector3d::UnitX()) *
                  Eigen::AngleAxisd(tilts[i][1] / kRadToDeg, Eigen::Vector3d::UnitY()) *
                  Eigen::AngleAxisd(tilts[i][2] / kRadToDeg, Eigen::Vector3d::UnitZ()))
                     .toRotationMatrix();
    T.translation() = Eigen::Vector3d(0.004 * (i % 3 - 1), 0.003 * (i % 2), 0.22 + 0.01 * (i % 4)) - T.linear() * centre;
    rig.T_camera_target.push_back(T);
    rig.T_base_flange.push_back(rig.T_base_target * T.inverse() * rig.X.inverse());
  }
  return rig;
}

cv::Mat camera_matrix(const CameraIntrinsics& k) {
  return (cv::Mat_<double>(3, 3) << k.fx_px, 0, k.cx_px, 0, k.fy_px, k.cy_px, 0, 0, 1);
}
cv::Mat distortion(const CameraIntrinsics& k) {
  return (cv::Mat_<double>(1, 5) << k.distortion[0], k.distortion[1], k.distortion[2], k.distortion[3], k.distortion[4]);
}

// The rendered board with a sensor's blur and noise (σ = 3 grey levels), seeded.
cv::Mat noisy_image(const Rig& rig, std::size_t i) {
  cv::Mat img = render_checkerboard_image(rig.board, PinholeCamera(rig.k), rig.T_camera_target[i]);
  cv::GaussianBlur(img, img, cv::Size(0, 0), 0.7);
  cv::Mat noise(img.size(), CV_16S);
  cv::theRNG().state = 1000 + i;
  cv::randn(noise, 0, 3);
  cv::Mat out;
  img.convertTo(out, CV_16S);
  out += noise;
  out.convertTo(img, CV_8U);
  return img;
}

// OpenCV's reference chain for one image: findChessboardCorners + cornerSubPix.
std::vector<cv::Point2f> opencv_corners(const cv::Mat& grey, const CheckerboardSpec& board) {
  std::vector<cv::Point2f> corners;
  EXPECT_TRUE(cv::findChessboardCorners(grey, cv::Size(board.cols, board.rows), corners));
  cv::cornerSubPix(grey, corners, cv::Size(5, 5), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 0.01));
  return corners;
}

Eigen::Isometry3d from_rt(const cv::Mat& R, const cv::Mat& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = R.at<double>(r, c);
    T.translation()(r) = t.at<double>(r);
  }
  return T;
}
cv::Mat mat3(const Eigen::Matrix3d& R) {
  cv::Mat m(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m.at<double>(r, c) = R(r, c);
  return m;
}
cv::Mat vec3(const Eigen::Vector3d& t) { return (cv::Mat_<double>(3, 1) << t.x(), t.y(), t.z()); }

double mm(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) { return 1e3 * (a.translation() - b.translation()).norm(); }
double deg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return rotation_angle_between_rad(a.linear(), b.linear()) * kRadToDeg;
}

TEST(HandEyeStagesVsOpenCv, EveryStageMatchesOpenCvOnTheSameInputs) {
  const Rig rig = make_rig();
  const auto object = checkerboard_object_points_m(rig.board);
  const PinholeCamera camera(rig.k);

  // Stage: the pose file. Flange poses written as UR pose vectors and read back.
  testing::TempDir dir;
  std::string text = "# units: m\n# rotation: axis-angle\n";
  for (const auto& T : rig.T_base_flange) {
    const UrPose p = ur_pose_from_isometry(T);
    text += fmt::format("{:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g}\n", p[0], p[1], p[2], p[3], p[4], p[5]);
  }
  const PoseFile poses = load_pose_file(dir.write("poses.txt", text));
  ASSERT_EQ(poses.T_base_flange.size(), rig.T_base_flange.size());
  for (std::size_t i = 0; i < poses.T_base_flange.size(); ++i) {
    EXPECT_LT(mm(poses.T_base_flange[i], rig.T_base_flange[i]), 1e-9);
    EXPECT_LT(deg(poses.T_base_flange[i], rig.T_base_flange[i]), 1e-9);
  }

  // Stage: the intrinsics, distortion included — softpick's projection is OpenCV's.
  for (std::size_t i = 0; i < rig.T_camera_target.size(); ++i) {
    cv::Mat rvec, R = mat3(rig.T_camera_target[i].linear());
    cv::Rodrigues(R, rvec);
    std::vector<cv::Point2f> ref;
    cv::projectPoints(object, rvec, vec3(rig.T_camera_target[i].translation()), camera_matrix(rig.k),
                      distortion(rig.k), ref);
    const auto ours = project_checkerboard(rig.board, camera, rig.T_camera_target[i]);
    for (std::size_t j = 0; j < ref.size(); ++j) EXPECT_LT(cv::norm(ref[j] - ours[j]), 1e-3) << "view " << i;
  }

  // Stage: the corners. softpick's detector against OpenCV's chain on the same
  // noisy image: the same corners, in the same order, near the true projection.
  std::vector<HandEyeView> views;
  std::vector<std::vector<cv::Point2f>> ref_corners;
  for (std::size_t i = 0; i < rig.T_camera_target.size(); ++i) {
    const cv::Mat img = noisy_image(rig, i);
    const CornerDetection d = detect_checkerboard(img, rig.board);
    ASSERT_TRUE(d.found) << "view " << i;
    const auto ref = opencv_corners(img, rig.board);
    ASSERT_EQ(ref.size(), d.corners_px.size());
    const auto truth = project_checkerboard(rig.board, camera, rig.T_camera_target[i]);
    double sq = 0;
    for (std::size_t j = 0; j < ref.size(); ++j) {
      EXPECT_LT(cv::norm(ref[j] - d.corners_px[j]), 1e-4) << "view " << i << " corner " << j;
      sq += std::pow(cv::norm(d.corners_px[j] - truth[j]), 2);
    }
    EXPECT_LT(std::sqrt(sq / static_cast<double>(ref.size())), 0.25) << "view " << i << ": corners far from the truth";
    ref_corners.push_back(ref);
    views.push_back({fmt::format("view_{}", i), poses.T_base_flange[i], d.corners_px});
  }

  HandEyeOptions o;
  o.reject_outlier_views = false;
  const HandEyeResult r = calibrate_hand_eye(views, rig.k, rig.board, o);
  ASSERT_EQ(r.quality.per_pose.size(), views.size());

  // Stage: the board poses, against cv::solvePnP on OpenCV's corners.
  std::vector<cv::Mat> Rg, tg, Rc, tc;
  for (std::size_t i = 0; i < views.size(); ++i) {
    cv::Mat rvec, tvec, R;
    ASSERT_TRUE(cv::solvePnP(object, ref_corners[i], camera_matrix(rig.k), distortion(rig.k), rvec, tvec));
    cv::Rodrigues(rvec, R);
    const Eigen::Isometry3d ref = from_rt(R, tvec);
    EXPECT_LT(mm(r.quality.per_pose[i].T_camera_target, ref), 1e-3) << "view " << i;
    EXPECT_LT(deg(r.quality.per_pose[i].T_camera_target, ref), 1e-3) << "view " << i;
    EXPECT_LT(mm(ref, rig.T_camera_target[i]), 0.5) << "view " << i;
    Rg.push_back(mat3(rig.T_base_flange[i].linear()));
    tg.push_back(vec3(rig.T_base_flange[i].translation()));
    Rc.push_back(R);
    tc.push_back(tvec);
  }

  // Stage: the solvers. Tsai–Lenz in Eigen is OpenCV's Tsai to round-off on the
  // same motions: OpenCV's Tsai takes every pair i < j, as softpick's does, and
  // writes each motion from pose j back to pose i (the inverse of softpick's A and
  // B, the same equation) ...
  std::vector<Eigen::Isometry3d> A, B;
  for (std::size_t i = 0; i < views.size(); ++i)
    for (std::size_t j = i + 1; j < views.size(); ++j) {
      A.push_back(rig.T_base_flange[j].inverse() * rig.T_base_flange[i]);
      B.push_back(r.quality.per_pose[j].T_camera_target * r.quality.per_pose[i].T_camera_target.inverse());
    }
  cv::Mat Rx, tx;
  cv::calibrateHandEye(Rg, tg, Rc, tc, Rx, tx, cv::CALIB_HAND_EYE_TSAI);
  const Eigen::Isometry3d opencv_tsai = from_rt(Rx, tx);
  const Eigen::Isometry3d ours_tsai = solve_tsai_lenz(A, B);
  EXPECT_LT(mm(ours_tsai, opencv_tsai), 1e-6);
  EXPECT_LT(deg(ours_tsai, opencv_tsai), 1e-6);
  // ... and each method's closed form (Tsai on all pose pairs, the others on a
  // walk through the poses) matches OpenCV's on the capture order within 0.3 mm
  // and 0.05°, both within 1 mm and 0.1° of the truth.
  const std::pair<HandEyeMethod, cv::HandEyeCalibrationMethod> methods[] = {
      {HandEyeMethod::tsai, cv::CALIB_HAND_EYE_TSAI},       {HandEyeMethod::park, cv::CALIB_HAND_EYE_PARK},
      {HandEyeMethod::horaud, cv::CALIB_HAND_EYE_HORAUD},   {HandEyeMethod::andreff, cv::CALIB_HAND_EYE_ANDREFF},
      {HandEyeMethod::daniilidis, cv::CALIB_HAND_EYE_DANIILIDIS}};
  for (const auto& [ours, theirs] : methods) {
    SCOPED_TRACE(to_string(ours));
    cv::calibrateHandEye(Rg, tg, Rc, tc, Rx, tx, theirs);
    const Eigen::Isometry3d ref = from_rt(Rx, tx);
    const HandEyeMethod wanted = ours;  // clang 14 cannot capture a structured binding
    const auto it = std::find_if(r.methods.begin(), r.methods.end(), [&](const auto& m) { return m.method == wanted; });
    ASSERT_NE(it, r.methods.end());
    ASSERT_TRUE(it->ok) << it->error;
    RecordProperty(to_string(ours) + "_vs_opencv_mm", fmt::format("{:.4f}", mm(it->T_flange_camera, ref)));
    EXPECT_LT(mm(it->T_flange_camera, ref), 0.3);
    EXPECT_LT(deg(it->T_flange_camera, ref), 0.05);
    EXPECT_LT(mm(it->T_flange_camera, rig.X), 1.0);
    EXPECT_LT(deg(it->T_flange_camera, rig.X), 0.1);
    EXPECT_LT(mm(ref, rig.X), 1.0);
  }
}

}  // namespace
}  // namespace softpick
