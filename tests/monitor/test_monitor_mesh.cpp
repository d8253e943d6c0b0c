// The surface mesh and the deformation measures on disparity maps made by hand
// (a plane, a spherical cap), where every expected vertex, hole and displacement
// is known exactly.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "softpick/core/errors.hpp"
#include "softpick/monitor/deformation.hpp"
#include "softpick/monitor/surface_mesh.hpp"

namespace softpick::monitor {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

constexpr float kInf = std::numeric_limits<float>::infinity();

RectifiedStereo geometry() { return rectified_input(400, 0.06, {320, 240}).geometry; }

cv::Mat disc_mask(cv::Point centre = {160, 120}, int radius = 50) {
  cv::Mat m = cv::Mat::zeros(240, 320, CV_8U);
  cv::circle(m, centre, radius, cv::Scalar(255), cv::FILLED);
  return m;
}

/// Disparity of a plane at depth z_m inside `mask`, +inf outside.
cv::Mat plane_disparity(const cv::Mat& mask, double z_m) {
  cv::Mat d(mask.size(), CV_32F, cv::Scalar(kInf));
  d.setTo(static_cast<float>(geometry().disparity_px(z_m)), mask);
  return d;
}

/// Disparity of a sphere of `radius_m` whose front is at depth `front_m` on the
/// optical axis, pushed in by `dent(u, v)` [m] at pixel (u, v): the point seen
/// there moves along its ray so far that it lies dent(u, v) behind the sphere's
/// tangent plane (the displacement along the inward normal the monitor reports).
/// +inf where the rays miss the sphere.
template <typename Dent>
cv::Mat sphere_disparity(double front_m, double radius_m, Dent dent) {
  const RectifiedStereo g = geometry();
  const Eigen::Vector3d c(0, 0, front_m + radius_m);
  cv::Mat d(g.image_size, CV_32F, cv::Scalar(kInf));
  for (int v = 0; v < d.rows; ++v)
    for (int u = 0; u < d.cols; ++u) {
      const Eigen::Vector3d ray = Eigen::Vector3d((u - g.cx_px) / g.focal_px, (v - g.cy_px) / g.focal_px, 1).normalized();
      const double b = ray.dot(c), disc = b * b - (c.squaredNorm() - radius_m * radius_m);
      if (disc <= 0) continue;
      const Eigen::Vector3d p = (b - std::sqrt(disc)) * ray;
      const Eigen::Vector3d inward = (c - p).normalized();
      const Eigen::Vector3d q = p + dent(u, v) / ray.dot(inward) * ray;
      d.at<float>(v, u) = static_cast<float>(g.disparity_px(q.z()));
    }
  return d;
}

cv::Mat known_mask(const cv::Mat& disparity) { return disparity < 1e30f; }

TEST(MonitorMesh, SamplesAPlaneOnTheGrid) {
  const cv::Mat mask = disc_mask();
  MeshOptions o;
  o.step_px = 6;
  const SurfaceMesh m = build_surface_mesh(plane_disparity(mask, 0.25), mask, geometry(), Eigen::Isometry3d::Identity(), o);
  EXPECT_EQ(m.step_px, 6);
  EXPECT_EQ(m.origin_px, cv::Point(3, 3));
  EXPECT_EQ(m.grid_cols, 53);
  EXPECT_EQ(m.grid_rows, 40);
  ASSERT_EQ(m.vertex_of_sample.size(), 53u * 40u);
  ASSERT_GT(m.vertices_m.size(), 150u);
  EXPECT_EQ(m.vertex_pixels.size(), m.vertices_m.size());
  // Every vertex on the plane at its pixel; every sample inside the disc a vertex
  // (the window median reaches no further than 2 px, the disc's edge is a circle).
  const RectifiedStereo g = geometry();
  for (std::size_t i = 0; i < m.vertices_m.size(); ++i) {
    const cv::Point2f px = m.vertex_pixels[i];
    EXPECT_NEAR(m.vertices_m[i].z(), 0.25, 1e-6);
    EXPECT_NEAR(m.vertices_m[i].x(), (px.x - g.cx_px) * 0.25 / 400, 1e-6);
    EXPECT_NEAR(m.vertices_m[i].y(), (px.y - g.cy_px) * 0.25 / 400, 1e-6);
  }
  int inside = 0;
  for (int r = 0; r < m.grid_rows; ++r)
    for (int c = 0; c < m.grid_cols; ++c) {
      const cv::Point p(3 + 6 * c, 3 + 6 * r);
      const int v = m.vertex_of_sample[static_cast<std::size_t>(m.sample_index(r, c))];
      const double rad = cv::norm(p - cv::Point(160, 120));
      if (rad < 48) {
        ++inside;
        EXPECT_GE(v, 0) << "sample " << r << "," << c;
      }
      if (rad > 51) {
        EXPECT_EQ(v, -1) << "sample " << r << "," << c;
      }
    }
  EXPECT_GT(inside, 150);
  // Two triangles per square of four vertices, counter-clockwise seen from the
  // cameras: their normals point at the cameras (−z).
  int squares = 0;
  for (int r = 0; r + 1 < m.grid_rows; ++r)
    for (int c = 0; c + 1 < m.grid_cols; ++c) {
      bool all = true;
      for (int k : {m.sample_index(r, c), m.sample_index(r, c + 1), m.sample_index(r + 1, c), m.sample_index(r + 1, c + 1)})
        all = all && m.vertex_of_sample[static_cast<std::size_t>(k)] >= 0;
      squares += all ? 1 : 0;
    }
  EXPECT_EQ(m.faces.size(), 2u * static_cast<std::size_t>(squares));
  for (const Eigen::Vector3i& f : m.faces) {
    const Eigen::Vector3d n = (m.vertices_m[static_cast<std::size_t>(f[1])] - m.vertices_m[static_cast<std::size_t>(f[0])])
                                  .cross(m.vertices_m[static_cast<std::size_t>(f[2])] -
                                         m.vertices_m[static_cast<std::size_t>(f[0])]);
    EXPECT_LT(n.z(), 0);
  }
  EXPECT_EQ(m.hole_samples, 0);
}

TEST(MonitorMesh, VerticesAreInTheGripperFrame) {
  const cv::Mat mask = disc_mask();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.1, -0.02, 0.3);
  const cv::Mat d = plane_disparity(mask, 0.25);
  const SurfaceMesh in_camera = build_surface_mesh(d, mask, geometry(), Eigen::Isometry3d::Identity());
  const SurfaceMesh in_gripper = build_surface_mesh(d, mask, geometry(), T);
  ASSERT_EQ(in_camera.vertices_m.size(), in_gripper.vertices_m.size());
  for (std::size_t i = 0; i < in_camera.vertices_m.size(); ++i)
    EXPECT_LT((in_gripper.vertices_m[i] - T * in_camera.vertices_m[i]).norm(), 1e-12);
}

TEST(MonitorMesh, SamplesWithoutDisparityAreHolesNotFilled) {
  const cv::Mat mask = disc_mask();
  cv::Mat d = plane_disparity(mask, 0.25);
  const cv::Rect failed(140, 100, 24, 24);  // matches rejected there
  d(failed).setTo(kInf);
  const SurfaceMesh m = build_surface_mesh(d, mask, geometry(), Eigen::Isometry3d::Identity());
  int holes = 0;
  for (int r = 0; r < m.grid_rows; ++r)
    for (int c = 0; c < m.grid_cols; ++c) {
      const cv::Point p(m.origin_px.x + m.step_px * c, m.origin_px.y + m.step_px * r);
      const int v = m.vertex_of_sample[static_cast<std::size_t>(m.sample_index(r, c))];
      const cv::Rect deep(failed.x + 3, failed.y + 3, failed.width - 6, failed.height - 6);
      if (deep.contains(p)) {
        EXPECT_EQ(v, -2) << "sample at " << p;
        ++holes;
      }
    }
  EXPECT_GE(holes, 9);
  EXPECT_GE(m.hole_samples, holes);
  for (const cv::Point2f& px : m.vertex_pixels)
    EXPECT_FALSE(cv::Rect(failed.x + 3, failed.y + 3, failed.width - 6, failed.height - 6).contains(cv::Point(px)));
}

TEST(MonitorMesh, AFingerBitingIntoTheOutlineLeavesHoles) {
  cv::Mat mask = disc_mask();
  const cv::Rect finger(190, 108, 40, 24);  // over the disc's right edge
  mask(finger).setTo(0);
  const cv::Mat d = plane_disparity(mask, 0.25);
  MeshOptions convex;
  const SurfaceMesh with_hull = build_surface_mesh(d, mask, geometry(), Eigen::Isometry3d::Identity(), convex);
  MeshOptions own;
  own.convex_outline = false;
  const SurfaceMesh with_rows = build_surface_mesh(d, mask, geometry(), Eigen::Isometry3d::Identity(), own);
  int hull_holes = 0, row_holes = 0;
  for (int r = 0; r < with_hull.grid_rows; ++r)
    for (int c = 0; c < with_hull.grid_cols; ++c) {
      const cv::Point p(with_hull.origin_px.x + with_hull.step_px * c, with_hull.origin_px.y + with_hull.step_px * r);
      if (!finger.contains(p) || cv::norm(p - cv::Point(160, 120)) > 47) continue;
      const auto k = static_cast<std::size_t>(with_hull.sample_index(r, c));
      hull_holes += with_hull.vertex_of_sample[k] == -2 ? 1 : 0;
      row_holes += with_rows.vertex_of_sample[k] == -2 ? 1 : 0;
      EXPECT_EQ(with_rows.vertex_of_sample[k], -1) << "the row's own limits stop at the finger";
    }
  EXPECT_GE(hull_holes, 4) << "inside the convex outline: holes, reported";
  EXPECT_EQ(row_holes, 0);
}

TEST(MonitorMesh, BadInputIsRefused) {
  const cv::Mat mask = disc_mask();
  MeshOptions o;
  o.window_px = 4;
  EXPECT_THROW(build_surface_mesh(plane_disparity(mask, 0.25), mask, geometry(), Eigen::Isometry3d::Identity(), o),
               InputError);
  try {
    build_surface_mesh(cv::Mat(240, 320, CV_16S), mask, geometry(), Eigen::Isometry3d::Identity());
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("CV_16S"));
  }
}

// ---- deformation -------------------------------------------------------------

SurfaceMesh mesh_of(const cv::Mat& disparity, int step = 4) {
  MeshOptions o;
  o.step_px = step;
  o.window_px = 1;  // exact values: the maps are noiseless
  return build_surface_mesh(disparity, known_mask(disparity), geometry(), Eigen::Isometry3d::Identity(), o);
}

TEST(MonitorDeformation, ADentPushedInIsMeasuredAlongTheInwardNormal) {
  const cv::Mat ref = sphere_disparity(0.25, 0.035, [](int, int) { return 0.0; });
  // 3 mm in over a disc of 12 px around (150, 115), smoothly to nothing at 24 px.
  auto dent = [](int u, int v) {
    const double r = std::hypot(u - 150.0, v - 115.0);
    return r < 12 ? 0.003 : r < 24 ? 0.003 * 0.5 * (1 + std::cos(M_PI * (r - 12) / 12)) : 0.0;
  };
  const cv::Mat cur = sphere_disparity(0.25, 0.035, dent);
  const SurfaceMesh a = mesh_of(ref), b = mesh_of(cur);
  const DeformationMeasures m = compare_to_reference(a, b);
  EXPECT_EQ(m.vertices, static_cast<int>(b.vertices_m.size()));
  EXPECT_GT(m.compared_vertices, 300);
  ASSERT_EQ(m.displacement_mm.size(), m.compared_samples.size());
  EXPECT_NEAR(m.max_indentation_mm, 3.0, 0.15);
  double outside_worst = 0;
  for (std::size_t i = 0; i < m.compared_samples.size(); ++i) {
    const int k = m.compared_samples[i];
    const cv::Point p(a.origin_px.x + a.step_px * (k % a.grid_cols), a.origin_px.y + a.step_px * (k / a.grid_cols));
    const double r = std::hypot(p.x - 150.0, p.y - 115.0);
    if (r < 8) {
      EXPECT_NEAR(m.displacement_mm[i], 3.0, 0.15) << "at " << p;
    }
    if (r > 26) outside_worst = std::max(outside_worst, std::abs(m.displacement_mm[i]));
  }
  EXPECT_LT(outside_worst, 0.02);
  EXPECT_GT(m.mean_displacement_mm, 0);
  EXPECT_LT(m.volume_change, 0) << "pushed in: less volume above the reference plane";
  // Against itself: nothing moved.
  const DeformationMeasures same = compare_to_reference(a, a);
  EXPECT_DOUBLE_EQ(same.max_indentation_mm, 0);
  EXPECT_DOUBLE_EQ(same.area_change, 0);
  EXPECT_DOUBLE_EQ(same.volume_change, 0);
}

TEST(MonitorDeformation, ADentInAPlaneAddsArea) {
  const cv::Mat mask = disc_mask();
  const cv::Mat ref = plane_disparity(mask, 0.25);
  cv::Mat cur = ref.clone();
  cv::Mat dent = cv::Mat::zeros(mask.size(), CV_8U);
  cv::circle(dent, {160, 120}, 20, cv::Scalar(255), cv::FILLED);
  cur.setTo(static_cast<float>(geometry().disparity_px(0.254)), dent);
  const DeformationMeasures m = compare_to_reference(mesh_of(ref), mesh_of(cur));
  EXPECT_NEAR(m.max_indentation_mm, 4.0, 0.05);
  EXPECT_GT(m.area_change, 0.01) << "the dent's walls";
  EXPECT_DOUBLE_EQ(m.volume_change, 0) << "a plane has no volume above itself";
}

TEST(MonitorDeformation, OneWrongSampleDoesNotMakeTheMaximum) {
  const cv::Mat ref = sphere_disparity(0.25, 0.035, [](int, int) { return 0.0; });
  cv::Mat cur = ref.clone();
  // A lone bad match, 20 mm too deep, on one sample's pixel (step 4: samples at 2 + 4k).
  const RectifiedStereo g = geometry();
  const double z = g.focal_px * g.baseline_m / cur.at<float>(118, 158);
  cur.at<float>(118, 158) = static_cast<float>(g.disparity_px(z + 0.020));
  const DeformationMeasures m = compare_to_reference(mesh_of(ref), mesh_of(cur));
  double largest = 0;
  for (double v : m.displacement_mm) largest = std::max(largest, v);
  EXPECT_GT(largest, 15) << "the sample is there";
  EXPECT_LT(m.max_indentation_mm, 0.05) << "but one sample is not a dent";
}

TEST(MonitorDeformation, HolesAreCountedAndNotCompared) {
  const cv::Mat ref = sphere_disparity(0.25, 0.035, [](int, int) { return 0.0; });
  cv::Mat cur = ref.clone();
  cur(cv::Rect(150, 100, 20, 20)).setTo(kInf);  // a finger over the surface
  MeshOptions o;
  o.step_px = 4;
  o.window_px = 1;
  const cv::Mat mask = known_mask(ref);  // the object's outline did not change
  const SurfaceMesh a = build_surface_mesh(ref, mask, geometry(), Eigen::Isometry3d::Identity(), o);
  const SurfaceMesh b = build_surface_mesh(cur, mask, geometry(), Eigen::Isometry3d::Identity(), o);
  const DeformationMeasures m = compare_to_reference(a, b);
  EXPECT_EQ(m.hole_samples, 25);
  const int expected = static_cast<int>(a.vertices_m.size()) - 25;
  EXPECT_LE(m.compared_vertices, expected);
  EXPECT_GT(m.compared_vertices, expected - 20) << "only the outline's samples lack a normal";
  const auto per_vertex = displacement_per_vertex(b, m);
  ASSERT_EQ(per_vertex.size(), b.vertices_m.size());
  int nan = 0;
  for (double v : per_vertex) nan += std::isnan(v) ? 1 : 0;
  EXPECT_EQ(nan + m.compared_vertices, static_cast<int>(b.vertices_m.size()));
}

TEST(MonitorDeformation, GridsMustMatch) {
  const cv::Mat ref = sphere_disparity(0.25, 0.035, [](int, int) { return 0.0; });
  try {
    compare_to_reference(mesh_of(ref, 4), mesh_of(ref, 5));
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), AllOf(HasSubstr("every 5 px"), HasSubstr("every 4 px")));
  }
}

}  // namespace
}  // namespace softpick::monitor
