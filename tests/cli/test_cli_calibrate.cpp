// `softpick calibrate …` as a user runs it, against the simulated cell's
// calibration scene. Frames are RENDERED by the simulator (its true camera and
// hand–eye, which differ from the nominal config); the tests read that truth from
// the scene file, the calibration never sees it.
#include <fcntl.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <pty.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include "softpick/calib/calibration_files.hpp"
#include "softpick/calib/calibration_poses.hpp"
#include "softpick/calib/calibration_report.hpp"
#include "softpick/core/pose.hpp"
#include "softpick/sim/renderer.hpp"
#include "softpick/sim/scene.hpp"
#include "softpick/sim/world.hpp"
#include "support/run_command.hpp"
#include "support/temp_dir.hpp"

using ::testing::HasSubstr;
using namespace softpick;
using namespace softpick::testing;
namespace fs = std::filesystem;

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

fs::path scene_file() { return source_dir() / "config" / "scenes" / "calibration.yaml"; }
std::string sim_config() { return (source_dir() / "config" / "sim.yaml").string(); }

sim::TrueCameraSpec truth() { return sim::load_scene(scene_file()).camera; }

void expect_intrinsics_near_truth(const CameraIntrinsics& k, double tolerance = 0.005) {
  const CameraIntrinsics t = truth().intrinsics;
  EXPECT_NEAR(k.fx_px, t.fx_px, tolerance * t.fx_px);
  EXPECT_NEAR(k.fy_px, t.fy_px, tolerance * t.fy_px);
  EXPECT_NEAR(k.cx_px, t.cx_px, tolerance * t.cx_px);
  EXPECT_NEAR(k.cy_px, t.cy_px, tolerance * t.cy_px);
}

void expect_hand_eye_near_truth(const HandEyeCalibration& c, double mm = 0.5, double deg = 0.1) {
  const Eigen::Isometry3d X = truth().T_flange_camera;
  EXPECT_LT(1000 * (c.T_flange_camera.translation() - X.translation()).norm(), mm);
  EXPECT_LT(rotation_angle_between_rad(c.T_flange_camera.linear(), X.linear()) / kDeg, deg);
}

// Renders `count` views of the calibration scene from suggested poses (planned
// with the nominal calibration, as on the cell) into dir/images, and their
// flange poses into dir/poses.txt. `flange_offset` moves every flange (for a
// second, stereo camera).
void render_views(const fs::path& images, const fs::path& pose_file, int count,
                  const Eigen::Isometry3d& camera_offset = Eigen::Isometry3d::Identity(),
                  const char* name_format = "view_%02d.png") {
  const sim::Scene scene = sim::load_scene(scene_file());
  sim::World world(scene);
  sim::Renderer renderer(scene, 7);
  CalibrationPoseOptions o;
  o.count = count;
  const auto poses = suggest_calibration_poses(o, PinholeCamera(load_intrinsics(source_dir() / "calib/sim_nominal_intrinsics.yaml")),
                                               load_hand_eye(source_dir() / "calib/sim_nominal_handeye.yaml").T_flange_camera,
                                               CheckerboardSpec{});
  ASSERT_EQ(static_cast<int>(poses.size()), count);
  fs::create_directories(images);
  std::string text = "# units: m\n# rotation: axis-angle\n";
  const Eigen::Isometry3d X = scene.camera.T_flange_camera;
  for (int i = 0; i < count; ++i) {
    // Move the camera by camera_offset in its own frame: flange' = flange·X·offset·X⁻¹.
    const Eigen::Isometry3d flange = poses[static_cast<std::size_t>(i)].T_base_flange * X * camera_offset * X.inverse();
    const cv::Mat img = renderer.render(world, flange, 0.0, static_cast<std::uint64_t>(i));
    char name[32];
    std::snprintf(name, sizeof name, name_format, i);
    ASSERT_TRUE(cv::imwrite((images / name).string(), img));
    const UrPose u = ur_pose_from_isometry(flange);
    char line[256];
    std::snprintf(line, sizeof line, "%.9f %.9f %.9f %.9f %.9f %.9f\n", u[0], u[1], u[2], u[3], u[4], u[5]);
    text += line;
  }
  if (!pose_file.empty()) std::ofstream(pose_file) << text;
}

TEST(CliCalibrate, IntrinsicsAndHandEyeFromRenderedViewsMatchTheTruth) {
  TempDir dir;
  render_views(dir / "images", dir / "poses.txt", 15);
  auto r = run_command({softpick_cli(), "calibrate", "intrinsics", "--images", (dir / "images").string(), "--board", "11x8",
                        "--square-mm", "9.55", "--out", (dir / "k.yaml").string(), "--report",
                        (dir / "report.png").string()},
                       120);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_THAT(r.out, HasSubstr("saved"));
  IntrinsicsReport report;
  const CameraIntrinsics k = load_intrinsics(dir / "k.yaml", &report);
  expect_intrinsics_near_truth(k);
  EXPECT_GT(report.rms_px, 0);
  EXPECT_LT(report.rms_px, 0.5);
  EXPECT_EQ(report.per_view_errors_px.size() + report.dropped_views.size(), 15u);
  const cv::Mat png = cv::imread((dir / "report.png").string());
  EXPECT_EQ(png.cols, 1280);
  EXPECT_EQ(png.rows, 480 + kReportBarsHeightPx);

  r = run_command({softpick_cli(), "calibrate", "handeye", "--images", (dir / "images").string(), "--poses",
                   (dir / "poses.txt").string(), "--intrinsics", (dir / "k.yaml").string(), "--method", "park", "--out",
                   (dir / "he.yaml").string()},
                  120);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  const HandEyeCalibration he = load_hand_eye(dir / "he.yaml");
  expect_hand_eye_near_truth(he);
  EXPECT_GE(he.poses_used, 12);
  EXPECT_GT(he.residual_mm, 0);
}

// Images named view0 … view11 (no zero padding, as many cameras' tools save them)
// are matched to the pose file's lines in natural order: a plain string sort would
// pair view10 with the third pose. The refinement is tried, and the output says
// what was kept and why.
TEST(CliCalibrate, HandEyeMatchesUnpaddedImageNamesToPosesInNaturalOrderAndReportsTheRefinement) {
  TempDir dir;
  render_views(dir / "images", dir / "poses.txt", 12, Eigen::Isometry3d::Identity(), "view%d.png");
  auto r = run_command({softpick_cli(), "calibrate", "handeye", "--images", (dir / "images").string(), "--poses",
                        (dir / "poses.txt").string(), "--intrinsics",
                        (source_dir() / "calib/sim_intrinsics.yaml").string(), "--refine", "--robot-accuracy-mm",
                        "0.05", "--robot-accuracy-deg", "0.005", "--out", (dir / "he.yaml").string()},
                       120);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_LT(r.out.find("view2.png"), r.out.find("view10.png")) << r.out;
  EXPECT_THAT(r.out, HasSubstr("held-out prediction"));
  EXPECT_THAT(r.out, ::testing::ContainsRegex("refinement (kept|rejected)"));
  const HandEyeCalibration he = load_hand_eye(dir / "he.yaml");
  expect_hand_eye_near_truth(he);
  EXPECT_EQ(he.poses_used, 12);
  EXPECT_EQ(he.method, "tsai");
}

TEST(CliCalibrate, StereoFromTwoRenderedCameras) {
  TempDir dir;
  Eigen::Isometry3d offset = Eigen::Isometry3d::Identity();
  offset.translation() = Eigen::Vector3d(0.05, 0.0, 0.0);  // right camera 50 mm along the left one's x
  render_views(dir / "left", {}, 15);
  render_views(dir / "right", {}, 15, offset);
  auto r = run_command({softpick_cli(), "calibrate", "stereo", "--left", (dir / "left").string(), "--right",
                        (dir / "right").string(), "--out", (dir / "stereo.yaml").string()},
                       180);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  cv::FileStorage fsr((dir / "stereo.yaml").string(), cv::FileStorage::READ);
  ASSERT_TRUE(fsr.isOpened());
  cv::Mat T, R;
  fsr["T"] >> T;
  fsr["R"] >> R;
  ASSERT_EQ(T.total(), 3u);
  // p_right = R p_left + T: the right camera sits at +50 mm along x → T = (−0.05, 0, 0).
  EXPECT_NEAR(T.at<double>(0), -0.05, 0.0005);
  EXPECT_NEAR(T.at<double>(1), 0.0, 0.0005);
  EXPECT_NEAR(T.at<double>(2), 0.0, 0.0005);
  cv::Mat rv;
  cv::Rodrigues(R, rv);
  EXPECT_LT(cv::norm(rv) / kDeg, 0.25);  // the cameras are parallel
  EXPECT_LT(static_cast<double>(fsr["rms_px"]), 0.5);
}

TEST(CliCalibrate, MissingImageFolderIsBadInputNamingIt) {
  TempDir dir;
  const std::string missing = (dir / "no-such-folder").string();
  auto r = run_command({softpick_cli(), "calibrate", "intrinsics", "--images", missing, "--out", (dir / "k.yaml").string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr(missing));
  EXPECT_FALSE(fs::exists(dir / "k.yaml"));
}

TEST(CliCalibrate, PoseFileInMillimetresIsBadInputWithThePoseFileError) {
  TempDir dir;
  render_views(dir / "images", {}, 3);
  dir.write("poses.txt", "# units: mm\n# rotation: axis-angle\n1 2 3 0 0 0\n4 5 6 0 0 0\n7 8 9 0 0 0\n");
  dir.write("k.yaml", "");
  fs::copy_file(source_dir() / "calib/sim_nominal_intrinsics.yaml", dir / "k.yaml", fs::copy_options::overwrite_existing);
  auto r = run_command({softpick_cli(), "calibrate", "handeye", "--images", (dir / "images").string(), "--poses",
                        (dir / "poses.txt").string(), "--intrinsics", (dir / "k.yaml").string(), "--out",
                        (dir / "he.yaml").string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("poses.txt:1"));
  EXPECT_THAT(r.err, HasSubstr("millimetres"));
  EXPECT_FALSE(fs::exists(dir / "he.yaml"));
}

TEST(CliCalibrate, BadBoardIsBadInput) {
  TempDir dir;
  render_views(dir / "images", {}, 1);
  auto r = run_command({softpick_cli(), "calibrate", "intrinsics", "--images", (dir / "images").string(), "--board", "11by8",
                        "--out", (dir / "k.yaml").string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("11by8"));
}

TEST(CliCalibrate, AutoOnTheSimulatedCellRecoversTheTruth) {
  TempDir dir;
  auto r = run_command({softpick_cli(), "calibrate", "auto", "--config", sim_config(), "--views", "12", "--out-intrinsics",
                        (dir / "k.yaml").string(), "--out-handeye", (dir / "he.yaml").string(), "--report",
                        (dir / "r.png").string()},
                       240);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  expect_intrinsics_near_truth(load_intrinsics(dir / "k.yaml"));
  expect_hand_eye_near_truth(load_hand_eye(dir / "he.yaml"));
  EXPECT_FALSE(cv::imread((dir / "r.png").string()).empty());
}

// ---- the wizard in a pseudo-terminal ------------------------------------------------

class PtySession {
 public:
  explicit PtySession(const std::vector<std::string>& argv) {
    pid_ = forkpty(&fd_, nullptr, nullptr, nullptr);
    if (pid_ == 0) {
      std::vector<char*> args;
      for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
      args.push_back(nullptr);
      execv(args[0], args.data());
      _exit(127);
    }
  }
  ~PtySession() {
    if (pid_ > 0 && !reaped_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    if (fd_ >= 0) close(fd_);
  }
  bool ok() const { return pid_ > 0; }
  const std::string& output() const { return out_; }

  /// Reads until `text` has appeared `times` times in the whole output, or timeout.
  bool wait_for(const std::string& text, std::size_t times, double timeout_s) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (count(text) < times) {
      if (std::chrono::steady_clock::now() > end) return false;
      if (!read_some(100)) return count(text) >= times;
    }
    return true;
  }
  void send(const std::string& keys) { ASSERT_EQ(write(fd_, keys.data(), keys.size()), static_cast<ssize_t>(keys.size())); }
  int wait_exit(double timeout_s) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (std::chrono::steady_clock::now() < end) {
      read_some(50);
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        reaped_ = true;
        while (read_some(10)) {
        }
        return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      }
    }
    return -2;
  }

 private:
  std::size_t count(const std::string& text) const {
    std::size_t n = 0;
    for (auto p = out_.find(text); p != std::string::npos; p = out_.find(text, p + 1)) ++n;
    return n;
  }
  bool read_some(int timeout_ms) {
    pollfd p{fd_, POLLIN, 0};
    if (poll(&p, 1, timeout_ms) <= 0) return true;  // nothing yet, still alive
    char buf[4096];
    const ssize_t n = read(fd_, buf, sizeof buf);
    if (n <= 0) return false;  // the child closed the terminal
    out_.append(buf, static_cast<std::size_t>(n));
    return true;
  }
  pid_t pid_ = -1;
  int fd_ = -1;
  bool reaped_ = false;
  std::string out_;
};

TEST(CliCalibrate, WizardInAPseudoTerminalSavesACalibrationThatLoads) {
  TempDir dir;
  PtySession s({softpick_cli(), "calibrate", "--config", sim_config(), "--views", "12", "--out-intrinsics",
                (dir / "k.yaml").string(), "--out-handeye", (dir / "he.yaml").string(), "--report", (dir / "r.png").string()});
  ASSERT_TRUE(s.ok());
  const std::string prompt = "keys: Enter capture";
  ASSERT_TRUE(s.wait_for(prompt, 1, 60)) << s.output();
  std::size_t prompts = 1;
  auto key = [&](const std::string& k, double timeout_s = 60) {
    s.send(k);
    ASSERT_TRUE(s.wait_for(prompt, ++prompts, timeout_s)) << "after key '" << k << "':\n" << s.output();
  };
  for (int i = 0; i < 13; ++i) key("\r");  // go to the next suggested pose and capture
  EXPECT_THAT(s.output(), HasSubstr("board found"));
  EXPECT_THAT(s.output(), HasSubstr("running rms"));
  EXPECT_THAT(s.output(), HasSubstr("coverage x ["));
  key("d");  // drop the last view
  EXPECT_THAT(s.output(), HasSubstr("dropped view_13"));
  key("c", 120);  // compute and show the report
  EXPECT_THAT(s.output(), HasSubstr("hand-eye (T_flange_camera)"));
  EXPECT_THAT(s.output(), HasSubstr("100%"));
  s.send("a");
  ASSERT_EQ(s.wait_exit(60), 0) << s.output();
  EXPECT_THAT(s.output(), HasSubstr("saved " + (dir / "he.yaml").string()));
  expect_intrinsics_near_truth(load_intrinsics(dir / "k.yaml"));
  expect_hand_eye_near_truth(load_hand_eye(dir / "he.yaml"));
}

TEST(CliCalibrate, WizardQuitSavesNothing) {
  TempDir dir;
  auto r = run_command({softpick_cli(), "calibrate", "wizard", "--config", sim_config(), "--out-intrinsics",
                        (dir / "k.yaml").string(), "--out-handeye", (dir / "he.yaml").string()},
                       120, "\n\nq\n");
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_THAT(r.out, HasSubstr("view_02"));
  EXPECT_THAT(r.out, HasSubstr("quit: nothing saved"));
  EXPECT_FALSE(fs::exists(dir / "k.yaml"));
  EXPECT_FALSE(fs::exists(dir / "he.yaml"));
}

}  // namespace
