#pragma once
// Hand-to-stereo calibration, the paper's section III.A: a 4 × 3 checkerboard
// (4 squares along x, 3 along y: six black squares) lies in the gripper's palm.
//  1. In each rectified image the centres of the six black squares are found by
//     thresholding at the region's mean value and blob analysis, then sorted by
//     their known layout (see find_black_square_centres); not in the paper, and
//     on by default (HandStereoOptions): each centroid is moved to where its
//     square's centre projects, which perspective makes differ by ~0.1 px;
//  2. corresponding centres are triangulated by the mid-point method;
//  3. the pattern frame: X from the points along the rows (Eq. 1), Y orthogonal to
//     X (Eq. 2), Z = X × Y (Eq. 3), R = [X Y Z] (Eq. 4), the centre C with the
//     paper's x correction (Eq. 5): mean of (mean of p0 p1 p4 p5, mean of p2 p3),
//     taken as a vector (the paper writes it for the stereo x alone, its rows
//     running along x; as a vector it is the same there and exact at any turn);
//  4. Q_CB/SP = [R C] (Eq. 6: the pattern's pose in the stereo frame, as a point
//     map pattern → stereo), Q_CB/BH from the hand's frame and the pattern
//     thickness (Eq. 7, 4 mm by default), Q_SP/BH = Q_CB/BH · Q_CB/SP⁻¹ (Eq. 8).
// The general solution is offered beside it: PnP of the 6 centres in the left
// rectified image, refined over both images; the report says how far they differ.
//
// The pattern (its frame, in which find_black_square_centres sorts): origin at the
// centre of its top surface, X along the rows (the 4-square side), Y along the
// columns, Z = X × Y out of the palm (towards the cameras). Squares are `square_mm`
// wide, columns 0–3 at x = (−1.5, −0.5, 0.5, 1.5)·square, rows 0–2 at
// y = (+1, 0, −1)·square; a square is black where column + row is even:
//
//        +Y  row 0:  [p0]  ..  [p1]  ..         p0 (−1.5,  1)  p1 (0.5,  1)
//            row 1:   ..  [p2]  ..  [p3]        p2 (−0.5,  0)  p3 (1.5,  0)
//            row 2:  [p4]  ..  [p5]  ..    +X   p4 (−1.5, −1)  p5 (0.5, −1)   (× square)
//
// So Eq. 1's X = Σ(p_odd − p_even) runs along the rows, Eq. 2's Y' = (p0 − p4) +
// (p1 − p5) from row 2 to row 0, and the plain mean of the six centres lies
// square/6 on −X of the centre, which Eq. 5 corrects.
#include <Eigen/Geometry>
#include <array>
#include <opencv2/core.hpp>
#include <optional>

#include "softpick/monitor/stereo_geometry.hpp"

namespace softpick::monitor {

struct HandPattern {
  double square_mm = 10.0;     ///< side of one square of the 4 × 3 pattern
  double thickness_mm = 4.0;   ///< the pattern's thickness above the palm (the paper's 4 mm)
  /// The palm (the gripper frame's reference) → the pattern's lower surface:
  /// where the pattern lies in the gripper, from the gripper's drawing. Its frame
  /// has the pattern's axes and sits under the pattern's centre (so the pattern
  /// frame is this one moved thickness_mm along its z). It plays the part of the
  /// paper's GraspIt! hand frame in Eq. 7, whose diag(−1, −1, 1) rotation is the
  /// Barrett hand's own axes.
  Eigen::Isometry3d T_gripper_palm = Eigen::Isometry3d::Identity();
};

/// The six black-square centres in the pattern frame [m] (the layout above).
std::array<Eigen::Vector3d, 6> black_square_centres_in_pattern_m(const HandPattern& pattern);

/// Eq. 7: the pattern frame in the gripper frame (Q_CB/BH; p_gripper = T · p_pattern).
Eigen::Isometry3d T_gripper_pattern(const HandPattern& pattern);

/// Centres of the six black squares [px], sorted p0 … p5 by the layout above;
/// nullopt when six blobs making that layout are not found. The region's pixels
/// darker than its mean are black (the paper's threshold); an erosion splits the
/// squares where they touch at their corners; blobs touching the region's border
/// (the palm around the pattern's white margin) and specks are dropped; each
/// centre is the grey-level centroid of its square (the pixels within 3 px of the
/// blob, weighted by darkness, so the antialiased edges count as much as they are
/// covered: a tenth of a pixel better than the binary blob's centroid, which
/// matters at 10 mm squares). The paper colour-codes a square to tell the pattern's
/// orientation; here its asymmetry does, so plain (greyscale) patterns work, as do
/// colour-coded ones whose coded square is still darker than the mean: p2 is the
/// centre for which the centroid of four others (p0 p1 p4 p5) coincides with it (an
/// affine invariant, so it holds under any tilt), p3 is the sixth, X runs p2 → p3,
/// and because the pattern faces the camera (Z towards it) +Y lies to the left of
/// X in the image (the 2-D cross product X × (q − p2) is negative there).
std::optional<std::array<cv::Point2d, 6>> find_black_square_centres(const cv::Mat& rectified_bgr, const cv::Rect& roi);

/// Mid-point triangulation of a rectified correspondence: the midpoint of the
/// shortest segment between the two viewing rays, in the rectified left frame [m].
/// Computed from the geometry's focal, baseline, cx, cy and cx offset directly.
/// Throws GeometryError when the rays are parallel or meet behind the cameras
/// (disparity ≤ cx offset), InputError for a geometry that is not finite and > 0.
Eigen::Vector3d triangulate_midpoint(const RectifiedStereo& geometry, const cv::Point2d& left_px,
                                     const cv::Point2d& right_px);

/// Eqs. 1–6: the pattern's frame in the rectified left camera frame, Q_CB/SP (as an
/// isometry: p_rect = T · p_pattern). Throws GeometryError for degenerate points.
Eigen::Isometry3d pattern_frame_from_points(const std::array<Eigen::Vector3d, 6>& points_m);

struct HandStereoOptions {
  /// A blob centroid is the centroid of the square's IMAGE, which perspective
  /// draws towards the square's nearer side, differently in the two images (a
  /// tenth of a pixel at 30° of tilt: at 10 mm squares and 0.25 m, up to 2 mm and
  /// 0.5° on Eq. 8's result). On: each centroid is moved to its square centre's
  /// projection, the offset predicted from a first general pose. Off: the paper's
  /// centres as they are.
  bool perspective_correction = true;
};

struct HandStereoCalibration {
  Eigen::Isometry3d T_gripper_rect_paper;    ///< Eq. 8's result, as a gripper ← rectified-left transform
  Eigen::Isometry3d T_gripper_rect_general;  ///< the PnP solution
  /// How far the two solutions put the rectified left camera's origin apart [mm]
  /// and the angle between their rotations [°].
  double disagreement_mm = 0, disagreement_deg = 0;
  std::array<Eigen::Vector3d, 6> points_m;   ///< triangulated centres (rectified left frame)
  /// The sorted centres found in each image, as both solutions used them (after
  /// the perspective correction, when it is on).
  std::array<cv::Point2d, 6> left_px, right_px;
  double perspective_correction_px = 0;  ///< the largest centroid shift the correction made
  double general_rms_px = 0;  ///< reprojection RMS of the general solution over both images
};

/// Both solutions from one rectified pair of the pattern; throws GeometryError
/// when the six centres are not found in both images (naming which).
HandStereoCalibration calibrate_hand_to_stereo(const cv::Mat& left_rect, const cv::Mat& right_rect,
                                               const cv::Rect& left_roi, const cv::Rect& right_roi,
                                               const RectifiedStereo& geometry, const HandPattern& pattern,
                                               const HandStereoOptions& options = {});

}  // namespace softpick::monitor
