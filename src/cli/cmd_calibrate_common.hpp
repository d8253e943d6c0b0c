#pragma once
// Shared pieces of `softpick calibrate …` (src/cli only): the board option, image
// folders, the printed reports, and the steps every mode ends with.
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "softpick/calib/calibration_report.hpp"
#include "softpick/calib/checkerboard.hpp"
#include "softpick/calib/hand_eye_calibration.hpp"
#include "softpick/calib/intrinsics_calibration.hpp"

namespace softpick::cli {

struct CalibrateOptions {
  // every mode
  std::string board = "11x8";
  double square_mm = 9.55;
  std::string out;
  std::string report;  // PNG
  // offline modes
  std::string images, poses, intrinsics, method = "tsai", left, right;
  bool refine = false;  // hand-eye: try the reprojection refinement (kept when it predicts held-out views better)
  double robot_accuracy_mm = 0.5;   // hand-eye: the arm's absolute accuracy, the refinement's prior
  double robot_accuracy_deg = 0.05;
  // cell modes (auto, wizard)
  std::string config, scene, target = "0,-0.40,0", out_intrinsics, out_handeye;
  int views = 15;
  bool free_drive = false;
  unsigned seed = 1;
  double joint_speed_rad_s = 1.0;
  double settle_s = 0.2;
  std::string save_views;  // folder for the captured images + poses.txt
  // latency
  double latency_sweep_m = 0.12;
  double latency_speed_m_s = 0.10;
  int latency_cycles = 4;
};

/// "COLSxROWS" inner corners + square side → validated spec; InputError naming the text.
CheckerboardSpec parse_board(const std::string& text, double square_mm);

/// Image files (png, jpg, jpeg, bmp, tif, tiff) of a folder in natural file-name
/// order. InputError naming the folder when it is missing, not a folder or holds no image.
std::vector<std::filesystem::path> list_images(const std::string& dir, const std::string& option);

/// One image and what the detector found in it.
struct DetectedImage {
  std::string name;
  bool found = false;
  std::vector<cv::Point2f> corners_px;
};

/// Reads and searches every image; InputError for an unreadable image or sizes
/// that differ (naming both). Prints one line per image.
std::vector<DetectedImage> detect_images(const std::vector<std::filesystem::path>& files, const CheckerboardSpec& spec,
                                         cv::Size& image_size);

/// "[########------] 0.57"
std::string bar(double fraction, int width = 20);
std::string coverage_line(const CoverageScores& c);

void print_intrinsics(const IntrinsicsCalibrationResult& r);
void print_hand_eye(const HandEyeResult& r);

/// Writes the report PNG of an intrinsics calibration when `path` is not empty.
void write_report(const std::string& path, const std::vector<CalibrationView>& views,
                  const IntrinsicsCalibrationResult& result, const CheckerboardSpec& spec, cv::Size image_size,
                  const std::string& title);

/// softpick calibrate hand-stereo.
struct HandStereoCliOptions {
  std::string left, right;      ///< one image of the pattern from each camera
  std::string stereo;           ///< stereo calibration file, or:
  bool rectified = false;       ///< the pair is already rectified
  double focal_px = 0, baseline_m = 0, cx_offset_px = 0;
  std::string left_roi, right_roi;  ///< "x,y,w,h": where the pattern is in each image
  double square_mm = 10.0, thickness_mm = 4.0;
  std::string palm_pose;        ///< "x,y,z,rx,ry,rz": the palm in the gripper frame (default: identity)
  std::string expected;         ///< "x,y,z,rx,ry,rz": a drawing's T_gripper_rect to compare with
  std::string method = "paper"; ///< which solution is saved: paper | pnp
  std::string out;
};

int run_calibrate_intrinsics(const CalibrateOptions& o);
int run_calibrate_hand_stereo(const HandStereoCliOptions& o);
int run_calibrate_handeye(const CalibrateOptions& o);
int run_calibrate_stereo(const CalibrateOptions& o);
int run_calibrate_auto(const CalibrateOptions& o);
int run_calibrate_wizard(const CalibrateOptions& o);
int run_calibrate_latency(const CalibrateOptions& o);

}  // namespace softpick::cli
