#include "softpick/monitor/hand_stereo_calibration.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "softpick/core/errors.hpp"
#include "softpick/core/pose.hpp"

namespace softpick::monitor {
namespace {

/// A blob smaller than this is a speck, not a square, whatever the others are.
constexpr int kMinSquareAreaPx = 12;
/// The six squares' areas differ by foreshortening, but not by more than this.
constexpr double kMinAreaRatio = 0.35;
/// |centroid(p0 p1 p4 p5) − p2| and the rows' deviation from parallelism, as
/// fractions of the p2 → p3 distance (two squares): perspective bends both a little.
constexpr double kMaxCentreResidual = 0.15;
constexpr double kMaxRowMismatch = 0.35;

void check_geometry(const RectifiedStereo& g) {
  // Our own check (not validate()): the triangulation needs only these numbers.
  auto bad = [](double v) { return !std::isfinite(v); };
  if (bad(g.focal_px) || g.focal_px <= 0 || bad(g.baseline_m) || g.baseline_m <= 0 || bad(g.cx_px) ||
      bad(g.cy_px) || bad(g.cx_offset_px))
    throw InputError(fmt::format(
        "hand-to-stereo calibration: rectified geometry must have finite focal_px > 0 (got {}), baseline_m > 0 "
        "(got {}) and finite cx_px, cy_px, cx_offset_px (got {}, {}, {})",
        g.focal_px, g.baseline_m, g.cx_px, g.cy_px, g.cx_offset_px));
}

double cross2(const cv::Point2d& a, const cv::Point2d& b) { return a.x * b.y - a.y * b.x; }

/// Sorts six centres p0 … p5 by the pattern's layout (see the header), or nullopt
/// when they do not make it.
std::optional<std::array<cv::Point2d, 6>> sort_by_layout(const std::array<cv::Point2d, 6>& c) {
  // p2: the centre that the other four (all but p3) surround symmetrically.
  int best_p2 = -1, best_p3 = -1;
  double best_residual = 1e300;
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) {
      if (i == j) continue;
      cv::Point2d mean(0, 0);
      for (int k = 0; k < 6; ++k)
        if (k != i && k != j) mean += c[k] * 0.25;
      const double residual = cv::norm(mean - c[i]) / std::max(cv::norm(c[j] - c[i]), 1e-9);
      if (residual < best_residual) {
        best_residual = residual;
        best_p2 = i;
        best_p3 = j;
      }
    }
  if (best_residual > kMaxCentreResidual) return std::nullopt;
  const cv::Point2d p2 = c[best_p2], p3 = c[best_p3], x_axis = p3 - p2;
  std::vector<cv::Point2d> plus_y, minus_y;
  for (int k = 0; k < 6; ++k) {
    if (k == best_p2 || k == best_p3) continue;
    (cross2(x_axis, c[k] - p2) < 0 ? plus_y : minus_y).push_back(c[k]);
  }
  if (plus_y.size() != 2 || minus_y.size() != 2) return std::nullopt;
  auto by_x = [&](const cv::Point2d& a, const cv::Point2d& b) { return a.dot(x_axis) < b.dot(x_axis); };
  std::sort(plus_y.begin(), plus_y.end(), by_x);
  std::sort(minus_y.begin(), minus_y.end(), by_x);
  const std::array<cv::Point2d, 6> s{plus_y[0], plus_y[1], p2, p3, minus_y[0], minus_y[1]};
  // The three rows run the same way over the same two squares.
  const double len = cv::norm(x_axis);
  if (cv::norm((s[1] - s[0]) - x_axis) > kMaxRowMismatch * len ||
      cv::norm((s[5] - s[4]) - x_axis) > kMaxRowMismatch * len)
    return std::nullopt;
  return s;
}

/// T (6-vector: rotation vector, translation) applied on the left of T0.
Eigen::Isometry3d perturbed(const Eigen::Isometry3d& T0, const Eigen::Matrix<double, 6, 1>& delta) {
  Eigen::Isometry3d D = Eigen::Isometry3d::Identity();
  D.linear() = matrix_from_rotation_vector(delta.head<3>());
  D.translation() = delta.tail<3>();
  return D * T0;
}

/// Reprojection residuals [px] of the pattern points seen from T_rect_pattern in
/// the rectified left and right images (the right camera is the left one moved B
/// along x, with its principal point cx_offset further right).
Eigen::Matrix<double, 24, 1> stereo_residuals(const RectifiedStereo& g, const Eigen::Isometry3d& T_rect_pattern,
                                              const std::array<Eigen::Vector3d, 6>& object_m,
                                              const std::array<cv::Point2d, 6>& left_px,
                                              const std::array<cv::Point2d, 6>& right_px) {
  Eigen::Matrix<double, 24, 1> r;
  for (int i = 0; i < 6; ++i) {
    const Eigen::Vector3d p = T_rect_pattern * object_m[i];
    const double z = std::max(p.z(), 1e-6);
    const double v = g.focal_px * p.y() / z + g.cy_px;
    r(4 * i + 0) = g.focal_px * p.x() / z + g.cx_px - left_px[i].x;
    r(4 * i + 1) = v - left_px[i].y;
    r(4 * i + 2) = g.focal_px * (p.x() - g.baseline_m) / z + g.cx_px + g.cx_offset_px - right_px[i].x;
    r(4 * i + 3) = v - right_px[i].y;
  }
  return r;
}

/// Gauss–Newton over both images from the left image's PnP pose.
Eigen::Isometry3d refine_over_both_images(const RectifiedStereo& g, Eigen::Isometry3d T,
                                          const std::array<Eigen::Vector3d, 6>& object_m,
                                          const std::array<cv::Point2d, 6>& left_px,
                                          const std::array<cv::Point2d, 6>& right_px) {
  constexpr int kIterations = 20;
  constexpr double kStep = 1e-7;  // numeric derivative: rad and m, far below the pose's accuracy
  for (int it = 0; it < kIterations; ++it) {
    const auto r0 = stereo_residuals(g, T, object_m, left_px, right_px);
    Eigen::Matrix<double, 24, 6> J;
    for (int k = 0; k < 6; ++k) {
      Eigen::Matrix<double, 6, 1> d = Eigen::Matrix<double, 6, 1>::Zero();
      d(k) = kStep;
      J.col(k) = (stereo_residuals(g, perturbed(T, d), object_m, left_px, right_px) -
                  stereo_residuals(g, perturbed(T, -d), object_m, left_px, right_px)) /
                 (2 * kStep);
    }
    const Eigen::Matrix<double, 6, 1> step = (J.transpose() * J).ldlt().solve(-J.transpose() * r0);
    if (!step.allFinite()) break;
    const Eigen::Isometry3d next = perturbed(T, step);
    if (stereo_residuals(g, next, object_m, left_px, right_px).squaredNorm() > r0.squaredNorm()) break;
    T = next;
    if (step.norm() < 1e-12) break;
  }
  return T;
}

/// The planar PnP candidates of the left image (IPPE gives the two poses a
/// planar target allows; a face-on pattern makes them nearly equally good).
std::vector<Eigen::Isometry3d> pnp_left(const RectifiedStereo& g, const std::array<Eigen::Vector3d, 6>& object_m,
                                        const std::array<cv::Point2d, 6>& left_px) {
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  for (int i = 0; i < 6; ++i) {
    obj.emplace_back(object_m[i].x(), object_m[i].y(), object_m[i].z());
    img.push_back(left_px[i]);
  }
  const cv::Matx33d K(g.focal_px, 0, g.cx_px, 0, g.focal_px, g.cy_px, 0, 0, 1);
  std::vector<cv::Mat> rvecs, tvecs;
  cv::solvePnPGeneric(obj, img, K, cv::noArray(), rvecs, tvecs, false, cv::SOLVEPNP_IPPE);
  std::vector<Eigen::Isometry3d> poses;
  for (std::size_t k = 0; k < rvecs.size(); ++k) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = matrix_from_rotation_vector(
        Eigen::Vector3d(rvecs[k].at<double>(0), rvecs[k].at<double>(1), rvecs[k].at<double>(2)));
    T.translation() = Eigen::Vector3d(tvecs[k].at<double>(0), tvecs[k].at<double>(1), tvecs[k].at<double>(2));
    if (T.translation().z() > 0) poses.push_back(T);
  }
  if (poses.empty()) throw GeometryError("hand-to-stereo calibration: PnP of the six centres found no pose in front "
                                         "of the cameras");
  return poses;
}

/// The general solution: each PnP candidate refined over both images, the one
/// that explains the twelve centres best.
Eigen::Isometry3d general_pose(const RectifiedStereo& g, const std::array<Eigen::Vector3d, 6>& object_m,
                               const std::array<cv::Point2d, 6>& left_px, const std::array<cv::Point2d, 6>& right_px) {
  Eigen::Isometry3d best = Eigen::Isometry3d::Identity();
  double best_cost = std::numeric_limits<double>::infinity();
  for (const auto& T0 : pnp_left(g, object_m, left_px)) {
    const Eigen::Isometry3d T = refine_over_both_images(g, T0, object_m, left_px, right_px);
    const double cost = stereo_residuals(g, T, object_m, left_px, right_px).squaredNorm();
    if (cost < best_cost) {
      best_cost = cost;
      best = T;
    }
  }
  return best;
}

/// Where each square's image has its area centroid (what a blob centroid measures),
/// relative to the projection of the square's centre [px], seen from T_rect_pattern
/// in the left or right rectified image. Perspective draws the centroid towards
/// the square's nearer side: a tenth of a pixel at 30° of tilt, but different in
/// the two images, so it biases the disparities and the Eq. 1–2 axes.
std::array<cv::Point2d, 6> centroid_offsets_px(const RectifiedStereo& g, const Eigen::Isometry3d& T_rect_pattern,
                                               const HandPattern& pattern, bool right) {
  constexpr int kSamples = 24;  // per side: the offset to ~1e-4 px
  const double side_m = pattern.square_mm * 1e-3;
  const double shift_m = right ? g.baseline_m : 0.0, cx = right ? g.cx_px + g.cx_offset_px : g.cx_px;
  auto project = [&](const Eigen::Vector3d& q) {
    return cv::Point2d(g.focal_px * (q.x() - shift_m) / q.z() + cx, g.focal_px * q.y() / q.z() + g.cy_px);
  };
  const auto centres = black_square_centres_in_pattern_m(pattern);
  std::array<cv::Point2d, 6> offsets;
  for (int i = 0; i < 6; ++i) {
    double sw = 0;
    cv::Point2d sum(0, 0);
    for (int a = 0; a < kSamples; ++a)
      for (int b = 0; b < kSamples; ++b) {
        const Eigen::Vector3d q =
            T_rect_pattern * (centres[i] + side_m * Eigen::Vector3d((a + 0.5) / kSamples - 0.5,
                                                                    (b + 0.5) / kSamples - 0.5, 0));
        // A plane's image area per unit of its own area goes as 1/z³.
        const double w = 1.0 / (q.z() * q.z() * q.z());
        sw += w;
        sum += w * project(q);
      }
    offsets[i] = sum / sw - project(T_rect_pattern * centres[i]);
  }
  return offsets;
}

std::string describe(const cv::Rect& r) { return fmt::format("ROI x {} y {} {}×{} px", r.x, r.y, r.width, r.height); }

}  // namespace

std::array<Eigen::Vector3d, 6> black_square_centres_in_pattern_m(const HandPattern& pattern) {
  const double s = pattern.square_mm * 1e-3;
  return {Eigen::Vector3d(-1.5 * s, s, 0),  Eigen::Vector3d(0.5 * s, s, 0),   Eigen::Vector3d(-0.5 * s, 0, 0),
          Eigen::Vector3d(1.5 * s, 0, 0),   Eigen::Vector3d(-1.5 * s, -s, 0), Eigen::Vector3d(0.5 * s, -s, 0)};
}

Eigen::Isometry3d T_gripper_pattern(const HandPattern& pattern) {
  if (!std::isfinite(pattern.thickness_mm) || pattern.thickness_mm < 0 || !std::isfinite(pattern.square_mm) ||
      pattern.square_mm <= 0 || !pattern.T_gripper_palm.matrix().allFinite())
    throw InputError(fmt::format("hand pattern: square_mm ({}) must be > 0, thickness_mm ({}) ≥ 0 and the palm pose "
                                 "finite",
                                 pattern.square_mm, pattern.thickness_mm));
  // The black squares' centres lie on the top surface, thickness above the palm.
  return pattern.T_gripper_palm * Eigen::Translation3d(0, 0, pattern.thickness_mm * 1e-3);
}

std::optional<std::array<cv::Point2d, 6>> find_black_square_centres(const cv::Mat& rectified_bgr, const cv::Rect& roi) {
  if (rectified_bgr.empty()) return std::nullopt;
  const cv::Rect r = roi & cv::Rect(0, 0, rectified_bgr.cols, rectified_bgr.rows);
  if (r.width < 8 || r.height < 8) return std::nullopt;
  cv::Mat grey;
  if (rectified_bgr.channels() == 3)
    cv::cvtColor(rectified_bgr(r), grey, cv::COLOR_BGR2GRAY);
  else if (rectified_bgr.channels() == 1)
    grey = rectified_bgr(r).clone();
  else
    return std::nullopt;
  // The paper's threshold: the region's mean value.
  const double threshold = cv::mean(grey)[0];
  const cv::Mat dark = grey < threshold;
  // Diagonal neighbours meet at a corner, where the antialiased pixels around it
  // join them by a neck a pixel or two wide: an erosion cuts the necks, and the
  // cores are the blobs.
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3));
  cv::Mat core;
  cv::erode(dark, core, kernel);
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(core, labels, stats, centroids, 4, CV_32S);
  // A blob's centre is the grey-level centroid of its square: each pixel within
  // reach of its core weighs as much as it is dark, from 0 at the pattern's white
  // to 1 at its black. A binary centroid would move by a tenth of a pixel with
  // where the threshold cuts the antialiased edges; at 10 mm squares and 0.25 m
  // that is 0.2 mm of depth, half a degree of the pattern's tilt. Where two
  // squares meet at a corner, a pixel goes to the nearer core, split in
  // proportion near the middle, so neither square takes a share of the other.
  const cv::Scalar white = cv::mean(grey, ~dark), black = cv::mean(grey, core);
  const double contrast = std::max(white[0] - black[0], 1.0);
  cv::Mat darkness;
  grey.convertTo(darkness, CV_32F, -1.0 / contrast, white[0] / contrast);
  darkness = cv::max(cv::min(darkness, 1.0), 0.0);
  struct Blob {
    int area;
    cv::Mat distance;  // CV_32F over the region: from its core [px]
    cv::Point2d centre;
  };
  std::vector<Blob> blobs;
  for (int i = 1; i < n; ++i) {
    const int x = stats.at<int>(i, cv::CC_STAT_LEFT), y = stats.at<int>(i, cv::CC_STAT_TOP);
    const int w = stats.at<int>(i, cv::CC_STAT_WIDTH), h = stats.at<int>(i, cv::CC_STAT_HEIGHT);
    const int area = stats.at<int>(i, cv::CC_STAT_AREA);
    // Touching the region's border: the palm or something else around the pattern.
    const bool on_border = x <= 1 || y <= 1 || x + w >= r.width - 1 || y + h >= r.height - 1;
    if (on_border || area < kMinSquareAreaPx) continue;
    Blob b{area, cv::Mat(), {}};
    cv::distanceTransform(labels != i, b.distance, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    blobs.push_back(std::move(b));
  }
  // The core lost a pixel to the erosion; the antialiased edge is a pixel or two
  // further out.
  constexpr float kReachPx = 3.0f;
  for (std::size_t k = 0; k < blobs.size(); ++k) {
    double sw = 0, su = 0, sv = 0;
    for (int v = 0; v < r.height; ++v) {
      const float* own = blobs[k].distance.ptr<float>(v);
      const float* d = darkness.ptr<float>(v);
      for (int u = 0; u < r.width; ++u) {
        if (own[u] > kReachPx || d[u] <= 0) continue;
        float other = std::numeric_limits<float>::infinity();
        for (std::size_t j = 0; j < blobs.size(); ++j)
          if (j != k) other = std::min(other, blobs[j].distance.at<float>(v, u));
        const double share = std::clamp(0.5 + 0.5 * (other - own[u]), 0.0, 1.0);
        const double weight = d[u] * share;
        sw += weight;
        su += weight * u;
        sv += weight * v;
      }
    }
    blobs[k].centre = cv::Point2d(su / sw + r.x, sv / sw + r.y);
  }
  std::sort(blobs.begin(), blobs.end(), [](const Blob& a, const Blob& b) { return a.area > b.area; });
  // Six blobs of similar size making the layout: the largest such run, so a
  // larger dark object (a screw head, a shadow) inside the region is passed over.
  for (std::size_t first = 0; first + 6 <= blobs.size(); ++first) {
    if (blobs[first + 5].area < kMinAreaRatio * blobs[first].area) continue;
    std::array<cv::Point2d, 6> c;
    for (int k = 0; k < 6; ++k) c[k] = blobs[first + k].centre;
    if (auto sorted = sort_by_layout(c)) return sorted;
  }
  return std::nullopt;
}

Eigen::Vector3d triangulate_midpoint(const RectifiedStereo& geometry, const cv::Point2d& left_px,
                                     const cv::Point2d& right_px) {
  check_geometry(geometry);
  const double f = geometry.focal_px;
  const Eigen::Vector3d o_l = Eigen::Vector3d::Zero(), o_r(geometry.baseline_m, 0, 0);
  const Eigen::Vector3d d_l((left_px.x - geometry.cx_px) / f, (left_px.y - geometry.cy_px) / f, 1);
  const Eigen::Vector3d d_r((right_px.x - geometry.cx_px - geometry.cx_offset_px) / f,
                            (right_px.y - geometry.cy_px) / f, 1);
  // Closest points o_l + s·d_l and o_r + t·d_r: the normal equations of the
  // shortest segment between the rays.
  const Eigen::Vector3d w0 = o_l - o_r;
  const double a = d_l.dot(d_l), b = d_l.dot(d_r), c = d_r.dot(d_r), d = d_l.dot(w0), e = d_r.dot(w0);
  const double denom = a * c - b * b;
  if (!(std::abs(denom) > 1e-14 * a * c))
    throw GeometryError(fmt::format("mid-point triangulation: the rays of ({:.2f}, {:.2f}) and ({:.2f}, {:.2f}) are "
                                    "parallel (zero disparity)",
                                    left_px.x, left_px.y, right_px.x, right_px.y));
  const double s = (b * e - c * d) / denom, t = (a * e - b * d) / denom;
  if (s <= 0 || t <= 0)
    throw GeometryError(fmt::format("mid-point triangulation: the rays of ({:.2f}, {:.2f}) and ({:.2f}, {:.2f}) meet "
                                    "behind the cameras (disparity {:.2f} px ≤ cx offset {:.2f} px)",
                                    left_px.x, left_px.y, right_px.x, right_px.y, left_px.x - right_px.x,
                                    geometry.cx_offset_px));
  return 0.5 * ((o_l + s * d_l) + (o_r + t * d_r));
}

Eigen::Isometry3d pattern_frame_from_points(const std::array<Eigen::Vector3d, 6>& p) {
  for (const auto& q : p)
    if (!q.allFinite()) throw GeometryError("hand pattern frame: a triangulated centre is not finite");
  // Eq. 1: X along the rows.
  const Eigen::Vector3d x_sum = (p[1] - p[0]) + (p[3] - p[2]) + (p[5] - p[4]);
  if (x_sum.norm() < 1e-9) throw GeometryError("hand pattern frame: the rows have no direction (Eq. 1)");
  const Eigen::Vector3d X = x_sum.normalized();
  // Eq. 2: Y from row 2 to row 0, made orthogonal to X.
  const Eigen::Vector3d y_raw = (p[0] - p[4]) + (p[1] - p[5]);
  const Eigen::Vector3d y_orth = y_raw - y_raw.dot(X) * X;
  if (y_orth.norm() < 1e-9) throw GeometryError("hand pattern frame: the columns are parallel to the rows (Eq. 2)");
  const Eigen::Vector3d Y = y_orth.normalized();
  // Eqs. 3–4.
  const Eigen::Vector3d Z = X.cross(Y);
  // Eq. 5: the six centres' plain mean lies square/6 along the pattern's −X of its
  // centre (p2 p3 sit one column further along X than the others), so C averages
  // the centre of p0 p1 p4 p5 with that of p2 p3. The paper writes this for the
  // stereo x only, its pattern's rows running along the stereo x; taken as a
  // vector it is the same there and exact for a pattern turned any way.
  const Eigen::Vector3d centre = 0.5 * ((p[0] + p[1] + p[4] + p[5]) / 4 + (p[2] + p[3]) / 2);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = X;
  T.linear().col(1) = Y;
  T.linear().col(2) = Z;
  T.translation() = centre;
  return T;
}

HandStereoCalibration calibrate_hand_to_stereo(const cv::Mat& left_rect, const cv::Mat& right_rect,
                                               const cv::Rect& left_roi, const cv::Rect& right_roi,
                                               const RectifiedStereo& geometry, const HandPattern& pattern,
                                               const HandStereoOptions& options) {
  check_geometry(geometry);
  const Eigen::Isometry3d Q_CB_BH = T_gripper_pattern(pattern);  // validates the pattern
  const auto left = find_black_square_centres(left_rect, left_roi);
  const auto right = find_black_square_centres(right_rect, right_roi);
  if (!left || !right) {
    const std::string which = !left && !right ? fmt::format("the left ({}) and the right ({}) images",
                                                            describe(left_roi), describe(right_roi))
                              : !left         ? fmt::format("the left image ({})", describe(left_roi))
                                              : fmt::format("the right image ({})", describe(right_roi));
    throw GeometryError(fmt::format(
        "hand-to-stereo calibration: the six black squares of the 4 × 3 pattern were not found in {}: is the "
        "pattern in the region, whole, with its white margin, and lit evenly?",
        which));
  }
  HandStereoCalibration c;
  c.left_px = *left;
  c.right_px = *right;
  const auto object_m = black_square_centres_in_pattern_m(pattern);
  if (options.perspective_correction) {
    // The centroids' offsets from the centres hardly depend on the pose, so the
    // first general pose predicts them well enough.
    const Eigen::Isometry3d T0 = general_pose(geometry, object_m, c.left_px, c.right_px);
    const auto dl = centroid_offsets_px(geometry, T0, pattern, false);
    const auto dr = centroid_offsets_px(geometry, T0, pattern, true);
    for (int i = 0; i < 6; ++i) {
      c.left_px[i] -= dl[i];
      c.right_px[i] -= dr[i];
      c.perspective_correction_px = std::max({c.perspective_correction_px, cv::norm(dl[i]), cv::norm(dr[i])});
    }
  }
  for (int i = 0; i < 6; ++i) c.points_m[i] = triangulate_midpoint(geometry, c.left_px[i], c.right_px[i]);

  // The paper's solution: Eqs. 1–6, then Eq. 8.
  const Eigen::Isometry3d Q_CB_SP = pattern_frame_from_points(c.points_m);
  c.T_gripper_rect_paper = Q_CB_BH * Q_CB_SP.inverse();

  // The general solution: the pattern's pose that best explains the twelve
  // centres, from the left image's PnP refined over both images.
  const Eigen::Isometry3d T_rect_pattern = general_pose(geometry, object_m, c.left_px, c.right_px);
  c.general_rms_px =
      std::sqrt(stereo_residuals(geometry, T_rect_pattern, object_m, c.left_px, c.right_px).squaredNorm() / 24);
  c.T_gripper_rect_general = Q_CB_BH * T_rect_pattern.inverse();

  c.disagreement_mm = (c.T_gripper_rect_paper.translation() - c.T_gripper_rect_general.translation()).norm() * 1e3;
  c.disagreement_deg =
      rotation_angle_between_rad(c.T_gripper_rect_paper.linear(), c.T_gripper_rect_general.linear()) * 180 / M_PI;
  return c;
}

}  // namespace softpick::monitor
