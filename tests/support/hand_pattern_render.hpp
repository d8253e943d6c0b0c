#pragma once
// A rectified stereo pair of the hand-to-stereo calibration pattern (the paper's
// 4 × 3 checkerboard in the palm, section III.A) at a known pose, for the monitor's
// calibration tests. A small ray caster, supersampled so the squares' edges are
// antialiased as a camera's would be: the pattern board (white margin, six black
// squares, optionally the paper's colour-coded square; its sides light grey) lies
// thickness_m above a dark grey palm, in front of a darker background.
//
// Frames: the pattern frame of hand_stereo_calibration.hpp (origin at the centre
// of the board's top surface, X along the rows, Y towards row 0, Z out of the
// palm); the rectified left camera frame (x right, y down, z forward), the right
// camera baseline_m along its x with its principal point cx_offset_px further right.
// Pixel (u, v)'s centre is at (u, v). Seeded noise: reproducible bit for bit.
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <opencv2/core.hpp>

namespace softpick::testing {

struct HandPatternSceneParams {
  int width_px = 640, height_px = 480;
  double focal_px = 560, baseline_m = 0.06;
  double cx_px = 319.5, cy_px = 239.5, cx_offset_px = 0;
  double square_m = 0.010;
  double margin_m = 0.006;     ///< white border around the 4 × 3 squares
  double thickness_m = 0.004;  ///< board thickness: the palm lies this far below the pattern frame
  double palm_half_size_m = 0.05;
  /// The pattern frame in the rectified left camera frame (p_rect = T · p_pattern).
  Eigen::Isometry3d T_rect_pattern = Eigen::Isometry3d::Identity();
  bool pattern_present = true;  ///< false: the bare palm
  bool colour_code_p0 = true;   ///< p0's square dark blue, as the paper codes one square
  cv::Vec3d white_bgr{225, 225, 222}, black_bgr{28, 28, 28}, coded_bgr{120, 40, 18};
  cv::Vec3d side_bgr{185, 185, 185}, palm_bgr{72, 72, 78}, background_bgr{30, 28, 26};
  double noise_sigma = 1.5;  ///< per channel [grey levels]
  int supersampling = 8;     ///< rays per pixel axis where the board may be seen (edges to 1/128 px²)
  std::uint32_t seed = 1;
};

struct HandPatternImages {
  cv::Mat left, right;          ///< rectified BGR, CV_8UC3
  cv::Rect left_roi, right_roi;  ///< what the user would select: the board (with its margin) and a few pixels
  /// The true projections of the six black-square centres p0 … p5.
  std::array<cv::Point2d, 6> left_px, right_px;
};

HandPatternImages render_hand_pattern(const HandPatternSceneParams& params);

/// The six black-square centres p0 … p5 in the pattern frame [m].
std::array<Eigen::Vector3d, 6> hand_pattern_centres_m(double square_m);

}  // namespace softpick::testing
