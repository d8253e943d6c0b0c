#pragma once
// The `monitor:` section of the cell config: the stereo deformation monitor as
// the grasp's feedback stage. Plain data, read by load_cell_config (config part);
// the composition root (bringup) builds the stereo camera, the rectifier and the
// feedback stage from it.
#include <array>
#include <filesystem>
#include <string>

namespace softpick {

/// Which stereo pair: the simulated cell's rig, two live cameras (V4L2 devices or
/// stream URLs, as camera.device takes them), or two folders of recorded pairs.
enum class StereoSourceKind { sim, cameras, folders };

struct MonitorConfig {
  bool enabled = false;
  StereoSourceKind source = StereoSourceKind::sim;
  std::string left, right;  ///< cameras: device or URL; folders: the folders
  /// The pair's calibration (`softpick calibrate stereo`), or already-rectified
  /// input given by its geometry (rectified: true, focal_px, baseline_m).
  std::filesystem::path stereo_file;
  bool rectified = false;
  double focal_px = 0, baseline_m = 0, cx_offset_px = 0;
  int width_px = 640, height_px = 480;  ///< of the rectified images (rectified input)
  /// The hand-to-stereo calibration: T_gripper_rect (the rectified left camera in
  /// the gripper = flange frame).
  std::filesystem::path hand_stereo_file;
  /// The fruit's region in the left image; all 0: projected from its diameter.
  std::array<int, 4> roi_px{0, 0, 0, 0};
  double ease_at_mm = 2.0;   ///< indentation at which the grasp eases off (a vent pulse)
  double abort_at_mm = 4.0;  ///< indentation at which the grasp is aborted and vented
  /// Between two vent pulses: at least a frame, so the next pulse follows a new measure.
  double min_ease_interval_s = 0.05;
  /// How long each ease vents [s]: the soft gripper's on/off valve eases by pulses.
  double ease_vent_s = 0.015;
  std::string matcher = "bm";  ///< bm (Konolige block matching) or sgbm
  int min_disparity_px = 0;     ///< the search starts here: the fruit's nearest plausible depth sets it
  int num_disparities_px = 64;  ///< and spans this many (a multiple of 16)
  int block_size_px = 11;
  int grid_step_px = 6;
  std::filesystem::path measures_file;  ///< per-frame measures (JSON lines); empty: none
};

}  // namespace softpick
