#pragma once
// The object's surface as a triangle mesh (the paper's Figure 3): the masked
// disparity sampled on a regular grid along rows and columns, each row only
// between the object's contour limits on that row; each sample with a known
// disparity becomes a vertex in the gripper frame; two triangles join every grid
// square whose four corners are vertices. Samples without disparity (fingers,
// failed matches) are holes: no vertex, no triangle, and counted.
#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <vector>

#include "softpick/monitor/stereo_geometry.hpp"

namespace softpick::monitor {

struct SurfaceMesh {
  int grid_cols = 0, grid_rows = 0;  ///< sample grid
  int step_px = 0;
  cv::Point origin_px;               ///< pixel of grid sample (0, 0)
  /// Per grid sample (row-major grid_rows × grid_cols): index into vertices, −1
  /// when outside the object, −2 inside the object but without disparity (a hole).
  std::vector<int> vertex_of_sample;
  std::vector<Eigen::Vector3d> vertices_m;   ///< in the gripper frame [m]
  std::vector<cv::Point2f> vertex_pixels;    ///< left rectified pixel of each vertex
  std::vector<Eigen::Vector3i> faces;        ///< counter-clockwise seen from the cameras
  int hole_samples = 0;                      ///< samples inside the contour without disparity

  int sample_index(int row, int col) const noexcept { return row * grid_cols + col; }
};

struct MeshOptions {
  int step_px = 6;  ///< grid spacing in the left rectified image
  /// A sample's disparity is the median of the known disparities in the window of
  /// this side [px, odd] around it (1: the pixel alone); fewer than half known
  /// makes the sample a hole. The median is what keeps the matcher's noise out of
  /// the vertices (the paper's reason for sampling).
  int window_px = 5;
  /// true: a row's contour limits are those of the mask's convex hull, so an
  /// occluder biting into the outline (a finger at the fruit's edge) leaves holes
  /// rather than moving the outline in; false: the mask's own first and last pixel.
  bool convex_outline = true;
};

/// The sample grid of an image size: a fixed lattice, sample (r, c) at pixel
/// (step/2 + c·step, step/2 + r·step), so every mesh of the same size and step
/// shares it (sample k is the same pixel in the reference and in later frames).
/// Throws InputError for a step < 1 or an empty image.
SurfaceMesh empty_mesh_grid(cv::Size image_size, int step_px);

/// Samples `disparity` (masked_disparity's output) inside `mask` (left object
/// mask) into a mesh; vertices are T_gripper_rect · geometry.point_m(...).
/// Throws InputError when the sizes or types differ (CV_32F, CV_8U) or the options
/// are invalid.
SurfaceMesh build_surface_mesh(const cv::Mat& disparity, const cv::Mat& mask, const RectifiedStereo& geometry,
                               const Eigen::Isometry3d& T_gripper_rect, const MeshOptions& options = {});

}  // namespace softpick::monitor
